// seapick surface page: live cameras (H.264 through WebCodecs: video.js; else MJPEG <img>)
// and the HUD (Server-Sent Events).
"use strict";

const $ = (id) => document.getElementById(id);
const slots = new Map(); // camera name -> {slot, img}
let selected = "";
let lastState = null;

function fmt(v, digits = 2) {
  return v === null || v === undefined ? "–" : Number(v).toFixed(digits);
}

function mm(v) {
  return v ? v.map((x) => (x * 1000).toFixed(0)).join(", ") + " mm" : "–";
}

function cameraSlot(name) {
  let s = slots.get(name);
  if (s) return s;
  const slot = document.createElement("div");
  slot.className = "camera-slot";
  slot.dataset.camera = name;
  const img = document.createElement("img");
  img.className = "camera";
  img.alt = name + " camera";
  img.dataset.camera = name;
  const canvas = document.createElement("canvas");
  canvas.className = "camera";
  canvas.dataset.camera = name;
  const label = document.createElement("span");
  label.className = "label";
  label.textContent = name;
  const novideo = document.createElement("div");
  novideo.className = "novideo";
  novideo.textContent = "no video";
  slot.append(img, canvas, label, novideo);
  s = { slot, img, canvas, mode: "", view: null, failed: "" };
  const connect = () => {
    if (s.mode === "mjpeg") img.src = "/camera/" + encodeURIComponent(name) + ".mjpg?t=" + Date.now();
  };
  s.connect = connect;
  img.addEventListener("load", () => slot.classList.add("live"));
  img.addEventListener("error", () => {
    if (s.mode !== "mjpeg") return;
    slot.classList.remove("live");
    setTimeout(connect, 1000);
  });
  slot.addEventListener("click", () => selectCamera(name));
  slots.set(name, s);
  return s;
}

// H.264 through WebCodecs when the camera sends it and this page can decode it; else the
// camera's JPEGs as MJPEG (for a video camera: the ones the camera service decodes at image_fps).
function playCamera(s, camera) {
  const missing = webcodecsMissing();
  const reason = !camera.video ? "the camera sends JPEG" : s.failed || missing;
  const mode = reason ? "mjpeg" : "h264";
  if (mode === s.mode) return;
  s.mode = s.slot.dataset.mode = mode;
  s.slot.classList.remove("live");
  if (mode === "h264") {
    s.img.removeAttribute("src"); // closes the MJPEG stream
    s.view = new H264View(camera.name, s.canvas, () => s.slot.classList.add("live"), (why) => {
      s.failed = why;
      playCamera(s, camera);
    });
  } else {
    if (s.view) s.view.close();
    s.view = null;
    seapickVideo[camera.name] = { mode, reason, decoded: 0 };
    s.connect();
  }
}

function layoutCameras(cameras, wanted) {
  const names = cameras.map((c) => c.name);
  if (!names.length) return;
  const main = names.includes(wanted) ? wanted : names.includes(selected) ? selected : names[0];
  selected = main;
  for (const camera of cameras) {
    const name = camera.name;
    const s = cameraSlot(name);
    const slot = s.slot;
    playCamera(s, camera);
    const parent = name === main ? $("camera-main") : $("camera-thumbs");
    slot.classList.toggle("main", name === main);
    if (slot.parentElement !== parent) parent.append(slot);
  }
}

async function post(action, body) {
  const r = await fetch("/api/" + action, {
    method: "POST",
    headers: { "Content-Type": "application/json", "X-Seapick": "1" },
    body: JSON.stringify(body || {}),
  });
  const data = await r.json().catch(() => ({}));
  $("page-status").textContent = r.ok ? data.detail || "" : "refused: " + (data.error || r.status);
  return data;
}

function selectCamera(name) {
  selected = name;
  if (lastState) layoutCameras(lastState.cameras, name);
  post("camera", { name });
}

function setText(id, text, cls) {
  const el = $(id);
  el.textContent = text;
  if (cls !== undefined) el.className = cls;
}

function render(s) {
  lastState = s;
  const others = s.stations.filter((n) => n !== s.station);
  $("station").textContent = "station " + s.station + (others.length ? " (also online: " + others.join(", ") + ")" : "");
  const v = s.vehicle;
  if (!v) {
    setText("link", "no telemetry", "badge bad");
  } else {
    setText("link", v.stale ? "telemetry lost (" + fmt(v.age_s, 1) + " s)" : "autopilot " + v.link, v.stale || v.link !== "connected" ? "badge bad" : "badge ok");
    setText("armed", v.armed ? "ARMED" : "disarmed", v.armed ? "on" : "off");
    setText("mode", v.mode || "?");
    setText("depth", fmt(v.depth_m));
    setText("depth-target", v.depth_target_m === null ? "" : "(hold " + fmt(v.depth_target_m) + ")");
    setText("heading", fmt(v.heading_deg, 0));
    $("compass").style.transform = "rotate(" + (v.heading_deg || 0) + "deg)";
    setText("altitude", fmt(v.altitude_m));
    setText("battery", fmt(v.battery_v, 1));
    setText("motion", v.motion + (v.failsafe.length ? " | failsafe: " + v.failsafe.join(", ") : ""));
  }
  const lease = s.lease;
  setText("lease-holder", lease.holder ? (lease.mine ? lease.holder + " (this station)" : lease.holder) : "nobody");
  $("lease").className = "badge " + (lease.mine ? "ok" : lease.holder ? "warn" : "");
  $("take").disabled = lease.mine;
  $("release").disabled = !lease.mine;
  const t = s.teleop;
  if (t) {
    setText("teleop-mode", t.mode);
    const input = t.input === "none" ? "none" : (t.input_connected ? t.input_name || t.input : "disconnected") + (t.recentre_required && t.input_connected ? " (centre the sticks)" : "");
    setText("input", input, t.input_connected && !t.recentre_required ? "on" : "off");
    setText("gain", Math.round(t.gain * 100) + " %");
    setText("manual", t.holds_lease ? "x " + t.manual[0] + " y " + t.manual[1] + " z " + t.manual[2] + " r " + t.manual[3] : "(not driving)");
  }
  const a = s.arm;
  if (a) {
    setText("arm-motion", a.motion + " (" + a.link + ")" + (a.faults.length ? " | " + a.faults.join(", ") : ""));
    setText("arm-tip", mm(a.tip_m));
    setText("arm-target", t && t.arm_target_m ? mm(t.arm_target_m) + (t.arm_target_clamped ? " (edge)" : "") : mm(a.target_m));
    setText("gripper", a.gripper);
    setText("arm-pressures", a.pressures_kpa.length ? a.pressures_kpa.slice(0, 5).join(" / ") + " kPa" : "–");
  }
  const m = s.mission;
  if (m) {
    setText("mission-state", m.state + (m.paused ? " (paused)" : "") + (m.outcome !== "running" ? " – " + m.outcome : ""));
    setText("mission-detail", m.detail || "–");
    const c = m.counts;
    setText("mission-counts", "seen " + c.seen + "  picked " + c.picked + "  placed " + c.placed + "  tries " + c.attempts);
  }
  const ul = $("alerts");
  ul.replaceChildren(...s.alerts.map((al) => {
    const li = document.createElement("li");
    li.className = al.level;
    li.textContent = new Date(al.stamp_ns / 1e6).toLocaleTimeString() + " " + al.source + ": " + al.text;
    return li;
  }));
  layoutCameras(s.cameras, t ? t.camera : "");
  document.body.dataset.version = String(s.version);
}

function connect() {
  const es = new EventSource("/api/events");
  es.onmessage = (ev) => render(JSON.parse(ev.data));
  es.onerror = () => setText("link", "page server lost", "badge bad");
}

$("take").addEventListener("click", () => post("lease/take"));
$("release").addEventListener("click", () => post("lease/release"));
connect();
