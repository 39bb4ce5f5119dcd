// seapick surface page: H.264 cameras through WebCodecs. Access units (Annex B, SPS/PPS with
// every keyframe) come from the WebSocket /camera/<name>.h264; a VideoDecoder configured from
// the SPS (avc1.PPCCLL) draws them on a canvas. window.seapickVideo[name] tells what each
// camera does (mode "h264" or "mjpeg", frames decoded, why it fell back to MJPEG).
"use strict";

const seapickVideo = (window.seapickVideo = {});
const MAX_QUEUE = 8; // a decoder this far behind drops units up to the next keyframe
const MAX_ERRORS = 3; // decoder failures before the camera falls back to MJPEG

// Why this page cannot decode H.264 itself ("" when it can try).
function webcodecsMissing() {
  if (!window.isSecureContext) return "not a secure context (WebCodecs needs https or localhost)";
  if (typeof VideoDecoder !== "function") return "this browser has no WebCodecs VideoDecoder";
  return "";
}

// The codec string avc1.PPCCLL of an access unit's first SPS (profile, constraints, level).
function spsCodec(bytes) {
  const hex = (b) => b.toString(16).padStart(2, "0").toUpperCase();
  for (let i = 0; i + 6 < bytes.length; i++) {
    if (bytes[i] === 0 && bytes[i + 1] === 0 && bytes[i + 2] === 1 && (bytes[i + 3] & 0x1f) === 7) {
      return "avc1." + hex(bytes[i + 4]) + hex(bytes[i + 5]) + hex(bytes[i + 6]);
    }
  }
  return "";
}

class H264View {
  // fallback(reason) is called once when this camera cannot be played here.
  constructor(name, canvas, onLive, fallback) {
    this.name = name;
    this.canvas = canvas;
    this.onLive = onLive;
    this.fallback = fallback;
    this.stat = seapickVideo[name] = {
      mode: "h264", codec: "", received: 0, decoded: 0, dropped: 0, errors: 0, width: 0, height: 0, reason: "",
    };
    this.decoder = null;
    this.codec = "";
    this.pending = null; // units that came while the decoder was being configured
    this.closed = false;
    this.connect();
  }

  connect() {
    const scheme = location.protocol === "https:" ? "wss://" : "ws://";
    const ws = new WebSocket(scheme + location.host + "/camera/" + encodeURIComponent(this.name) + ".h264");
    ws.binaryType = "arraybuffer";
    ws.onmessage = (ev) => this.unit(ev.data);
    ws.onclose = () => {
      this.codec = ""; // the server starts a new connection at a keyframe
      if (!this.closed) setTimeout(() => this.closed || this.connect(), 1000);
    };
    this.ws = ws;
  }

  unit(buf) {
    if (this.closed) return;
    const head = new DataView(buf);
    const chunk = { key: (head.getUint8(0) & 1) === 1, stamp: head.getFloat64(1), data: new Uint8Array(buf, 9) };
    this.stat.received++;
    if (this.pending) return void this.pending.push(chunk);
    if (chunk.key) {
      const codec = spsCodec(chunk.data);
      if (codec && codec !== this.codec) return void this.configure(codec, chunk);
    }
    this.decode(chunk);
  }

  async configure(codec, first) {
    this.pending = [first];
    const config = { codec, optimizeForLatency: true };
    let supported = false;
    try {
      supported = (await VideoDecoder.isConfigSupported(config)).supported;
    } catch (e) {
      return this.fail("VideoDecoder refused " + codec + ": " + e.message);
    }
    if (this.closed) return;
    if (!supported) return this.fail("this browser's WebCodecs cannot decode " + codec);
    if (this.decoder && this.decoder.state !== "closed") this.decoder.close();
    this.decoder = new VideoDecoder({ output: (f) => this.draw(f), error: (e) => this.error(e) });
    this.decoder.configure(config);
    this.codec = this.stat.codec = codec;
    const pending = this.pending;
    this.pending = null;
    for (const c of pending) this.decode(c);
  }

  decode(c) {
    const d = this.decoder;
    if (!d || d.state !== "configured" || !this.codec) return void this.stat.dropped++;
    if (!c.key && (this.waitKey || d.decodeQueueSize > MAX_QUEUE)) {
      this.waitKey = true; // behind (or after an error): nothing until the next keyframe
      return void this.stat.dropped++;
    }
    this.waitKey = false;
    d.decode(new EncodedVideoChunk({ type: c.key ? "key" : "delta", timestamp: c.stamp, data: c.data }));
  }

  draw(frame) {
    const w = frame.displayWidth, h = frame.displayHeight;
    if (this.canvas.width !== w || this.canvas.height !== h) {
      this.canvas.width = w;
      this.canvas.height = h;
    }
    this.canvas.getContext("2d").drawImage(frame, 0, 0, w, h);
    frame.close();
    this.stat.decoded++;
    this.stat.width = w;
    this.stat.height = h;
    if (this.stat.decoded === 1) this.onLive();
  }

  error(e) {
    this.stat.errors++;
    this.codec = ""; // the decoder is closed: configured again at the next keyframe
    if (this.stat.errors >= MAX_ERRORS) this.fail("decoding failed " + this.stat.errors + " times: " + e.message);
  }

  fail(reason) {
    if (this.closed) return;
    this.stat.reason = reason;
    this.close();
    this.fallback(reason);
  }

  close() {
    this.closed = true;
    this.pending = null;
    if (this.ws) this.ws.close();
    if (this.decoder && this.decoder.state !== "closed") this.decoder.close();
  }
}
