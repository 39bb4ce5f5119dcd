"""A small RTSP server on 127.0.0.1 for the tests: one H.264 stream, RTP over the RTSP TCP
connection (RFC 2326 interleaved, RFC 6184 packetisation: single NAL units and FU-A), looping.

It is the RTSP a camera or BlueOS's camera manager speaks, cut down to what FFmpeg's client
needs: OPTIONS, DESCRIBE (SDP with sprop-parameter-sets), SETUP (TCP only: UDP is answered
461 Unsupported Transport), PLAY, GET_PARAMETER (keep-alive) and TEARDOWN.
"""

from __future__ import annotations

import base64
import socket
import socketserver
import struct
import threading
import time

from shared.video.annexb import NAL_PPS, NAL_SPS, nal_type, nal_units

MTU = 1200
CLOCK = 90_000


def rtp_packets(unit: bytes, seq: int, ts: int, ssrc: int, last: bool) -> list[bytes]:
    """RTP packets of one NAL unit (``last``: the access unit's final one gets the marker)."""
    payloads = []
    if len(unit) <= MTU:
        payloads.append(unit)
    else:
        indicator = (unit[0] & 0xE0) | 28  # FU-A
        body = unit[1:]
        chunks = [body[i : i + MTU] for i in range(0, len(body), MTU)]
        for k, chunk in enumerate(chunks):
            start, end = k == 0, k == len(chunks) - 1
            header = (0x80 if start else 0) | (0x40 if end else 0) | (unit[0] & 0x1F)
            payloads.append(bytes([indicator, header]) + chunk)
    out = []
    for k, payload in enumerate(payloads):
        marker = 0x80 if last and k == len(payloads) - 1 else 0
        head = struct.pack("!BBHII", 0x80, marker | 96, (seq + k) & 0xFFFF, ts & 0xFFFFFFFF, ssrc)
        out.append(head + payload)
    return out


class RtspServer:
    """Serves ``units`` ((access unit, keyframe, pts ns), Annex B) at ``fps`` to each client."""

    def __init__(self, units: list[tuple[bytes, bool, int]], fps: float = 30.0) -> None:
        self.units, self.fps = units, fps
        first = [u for u in nal_units(units[0][0])]
        self.sps = next(u for u in first if nal_type(u) == NAL_SPS)
        self.pps = next(u for u in first if nal_type(u) == NAL_PPS)
        self.sent: list[int] = []  # per client: access units sent
        self.sent_at: dict[int, float] = {}  # unit index -> when it was last sent (monotonic)
        self.clients = 0
        server = self

        class Handler(socketserver.BaseRequestHandler):
            def handle(self) -> None:
                server._serve(self.request)

        self._tcp = socketserver.ThreadingTCPServer(("127.0.0.1", 0), Handler)
        self._tcp.daemon_threads = True
        self.url = f"rtsp://127.0.0.1:{self._tcp.server_address[1]}/video_stream"
        self._stop = threading.Event()
        threading.Thread(target=self._tcp.serve_forever, daemon=True).start()

    def close(self) -> None:
        self._stop.set()
        self._tcp.shutdown()
        self._tcp.server_close()

    def _sdp(self) -> str:
        sets = ",".join(base64.b64encode(u).decode() for u in (self.sps, self.pps))
        profile = self.sps[1:4].hex()
        return (
            "v=0\r\no=- 0 0 IN IP4 127.0.0.1\r\ns=seapick test\r\nc=IN IP4 127.0.0.1\r\n"
            "t=0 0\r\nm=video 0 RTP/AVP 96\r\na=rtpmap:96 H264/90000\r\n"
            f"a=fmtp:96 packetization-mode=1;profile-level-id={profile};"
            f"sprop-parameter-sets={sets}\r\na=control:trackID=0\r\n"
        )

    def _serve(self, sock: socket.socket) -> None:
        self.clients += 1
        buf = b""
        session = f"{12345678 + self.clients}"
        channel = 0
        try:
            while not self._stop.is_set():
                while buf[:1] == b"$" and len(buf) >= 4:  # RTCP from the client: skipped
                    size = struct.unpack("!H", buf[2:4])[0]
                    if len(buf) < 4 + size:
                        break
                    buf = buf[4 + size :]
                if buf[:1] == b"$" or b"\r\n\r\n" not in buf:
                    data = sock.recv(4096)
                    if not data:
                        return
                    buf += data
                    continue
                head, buf = buf.split(b"\r\n\r\n", 1)
                lines = head.decode(errors="replace").split("\r\n")
                method, url = lines[0].split(" ")[:2]
                fields = {
                    k.strip().lower(): v.strip()
                    for k, _, v in (line.partition(":") for line in lines[1:])
                }
                length = int(fields.get("content-length", "0"))
                while len(buf) < length:
                    buf += sock.recv(4096)
                buf = buf[length:]
                cseq = fields.get("cseq", "0")
                extra, body, status = "", "", "200 OK"
                if method == "OPTIONS":
                    extra = "Public: OPTIONS, DESCRIBE, SETUP, PLAY, GET_PARAMETER, TEARDOWN\r\n"
                elif method == "DESCRIBE":
                    body = self._sdp()
                    extra = f"Content-Type: application/sdp\r\nContent-Base: {self.url}/\r\n"
                elif method == "SETUP":
                    transport = fields.get("transport", "")
                    if "TCP" not in transport:
                        status = "461 Unsupported Transport"
                    else:
                        part = next(
                            (p for p in transport.split(";") if p.startswith("interleaved=")),
                            "interleaved=0-1",
                        )
                        channel = int(part.split("=")[1].split("-")[0])
                        extra = (
                            f"Transport: RTP/AVP/TCP;unicast;interleaved={channel}-{channel + 1}"
                            f"\r\nSession: {session};timeout=60\r\n"
                        )
                elif method in ("PLAY", "GET_PARAMETER", "TEARDOWN"):
                    extra = f"Session: {session}\r\n"
                else:
                    status = "501 Not Implemented"
                reply = f"RTSP/1.0 {status}\r\nCSeq: {cseq}\r\n{extra}"
                reply += f"Content-Length: {len(body)}\r\n\r\n{body}"
                sock.sendall(reply.encode())
                if method == "PLAY":
                    threading.Thread(target=self._stream, args=(sock, channel), daemon=True).start()
                if method == "TEARDOWN":
                    return
        except OSError:
            return

    def _stream(self, sock: socket.socket, channel: int) -> None:
        index = len(self.sent)
        self.sent.append(0)
        seq, ssrc = 1, 0x5EA91C
        period = 1.0 / self.fps
        span_ns = self.units[-1][2] + int(1e9 / self.fps)
        start = time.monotonic()
        k = 0
        try:
            while not self._stop.is_set():
                unit, _, pts_ns = self.units[k % len(self.units)]
                loops = k // len(self.units)
                ts = (pts_ns + loops * span_ns) * CLOCK // 1_000_000_000
                nals = list(nal_units(unit))
                frames = b""
                for n, nal in enumerate(nals):
                    for packet in rtp_packets(nal, seq, ts, ssrc, n == len(nals) - 1):
                        frames += b"$" + bytes([channel]) + struct.pack("!H", len(packet)) + packet
                        seq += 1
                self.sent_at[k % len(self.units)] = time.monotonic()
                sock.sendall(frames)
                self.sent[index] += 1
                k += 1
                delay = start + k * period - time.monotonic()
                if delay > 0:
                    self._stop.wait(delay)
        except OSError:
            return
