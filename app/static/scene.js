// The 3D timeline: plays a run's recorded scene (GET /api/runs/{id}/scene, one chunk of steps a
// request) with plotly's WebGL meshes, from the dashboard's own origin. The table on its legs,
// the robot's torso and a 2-dof arm reaching to the hand are drawn around the recorded poses.
"use strict";

const SCENE_CHUNK = 1000;
const REAL_TIME = 20; // steps per second of the paper's real time (one step is 0.05 s)
const FRAME_MS = 33;
const BANG_COLOUR = "#fac814";
const PLAN_COLOUR = "#28aa50";
const BABBLE_COLOUR = "#8c8c96";
const ARM_COLOUR = "#7b8a99";
const BOX_FACES = [[0, 1, 3], [0, 3, 2], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 3, 7], [1, 7, 5]];

const scene = {
  runId: null,
  geometry: null,
  chunks: new Map(), // aligned start -> the API's answer
  loading: new Map(), // aligned start -> promise
  first: null,
  last: null,
  step: null,
  position: 0, // fractional step while playing
  playing: false,
  speed: String(REAL_TIME),
  follow: false,
  drawn: null,
  lastFrame: 0,
};

// --- geometry --------------------------------------------------------------------------------

function boxCorners(centre, axes) {
  // axes: three half-extent vectors; corner k has signs from bits 0, 1, 2 of k
  const corners = [];
  for (let k = 0; k < 8; k += 1) {
    const s = [k & 1 ? 1 : -1, k & 2 ? 1 : -1, k & 4 ? 1 : -1];
    corners.push([0, 1, 2].map((i) => centre[i] + s[0] * axes[0][i] + s[1] * axes[1][i]
      + s[2] * axes[2][i]));
  }
  return corners;
}

function rotate(q, v) {
  // q = [x, y, z, w] (PyBullet's order)
  const [x, y, z, w] = q;
  const tx = 2 * (y * v[2] - z * v[1]);
  const ty = 2 * (z * v[0] - x * v[2]);
  const tz = 2 * (x * v[1] - y * v[0]);
  return [v[0] + w * tx + (y * tz - z * ty), v[1] + w * ty + (z * tx - x * tz),
    v[2] + w * tz + (x * ty - y * tx)];
}

function alignedBox(centre, size, q = [0, 0, 0, 1]) {
  const half = size.map((s) => s / 2);
  return boxCorners(centre, [rotate(q, [half[0], 0, 0]), rotate(q, [0, half[1], 0]),
    rotate(q, [0, 0, half[2]])]);
}

function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
function add(a, b) { return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]; }
function scale(a, k) { return [a[0] * k, a[1] * k, a[2] * k]; }
function norm(a) { return Math.hypot(a[0], a[1], a[2]); }
function cross(a, b) {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}

function segmentBox(from, to, width) {
  const along = sub(to, from);
  const length = norm(along) || 1e-6;
  const u = scale(along, 1 / length);
  let v = cross(u, [0, 0, 1]);
  if (norm(v) < 1e-6) v = [1, 0, 0];
  v = scale(v, 1 / norm(v));
  const w = cross(u, v);
  return boxCorners(scale(add(from, to), 0.5),
    [scale(u, length / 2), scale(v, width / 2), scale(w, width / 2)]);
}

// The elbow of a two-link arm of equal links from the shoulder to the hand, bent upward.
function elbow(shoulder, hand, link) {
  const d = sub(hand, shoulder);
  const reach = Math.min(norm(d), 2 * link - 1e-6);
  const middle = add(shoulder, scale(d, 0.5));
  const rise = Math.sqrt(Math.max(0, link * link - (reach / 2) ** 2));
  let up = sub([0, 0, 1], scale(d, d[2] / (norm(d) ** 2 || 1)));
  up = norm(up) < 1e-6 ? [0, 0, 1] : scale(up, 1 / norm(up));
  return add(middle, scale(up, rise));
}

function mesh(boxes, name) {
  const trace = { type: "mesh3d", name, x: [], y: [], z: [], i: [], j: [], k: [],
    facecolor: [], flatshading: true, hoverinfo: "skip", showscale: false,
    lighting: { ambient: 0.55, diffuse: 0.8, specular: 0.1 } };
  for (const { corners, colour } of boxes) {
    const base = trace.x.length;
    for (const c of corners) { trace.x.push(c[0]); trace.y.push(c[1]); trace.z.push(c[2]); }
    for (const f of BOX_FACES) {
      trace.i.push(base + f[0]); trace.j.push(base + f[1]); trace.k.push(base + f[2]);
      trace.facecolor.push(colour);
    }
  }
  return trace;
}

function fixedTrace(geometry) {
  return mesh(geometry.fixed.map((box) => ({ corners: alignedBox(box.centre, box.size),
    colour: box.colour })), "world");
}

// The moving bodies at one recorded step: block, hand, and the arm reaching to the hand.
function movingTrace(geometry, frame) {
  const g = geometry;
  const hand = [frame.hand_x, frame.hand_y, g.hand_height];
  const shoulder = g.shoulder;
  const bend = elbow(shoulder, hand, g.arm_link);
  const handColour = frame.stack.length ? PLAN_COLOUR : BABBLE_COLOUR;
  const blockColour = frame.flags & 1 ? BANG_COLOUR : g.colours.block;
  return mesh([
    { corners: alignedBox([frame.x, frame.y, frame.z], [frame.length, g.block_depth,
      g.block_height], [frame.qx, frame.qy, frame.qz, frame.qw]), colour: blockColour },
    { corners: alignedBox(hand, [g.hand_size, g.hand_size, g.hand_size]), colour: handColour },
    { corners: segmentBox(shoulder, bend, g.arm_width), colour: ARM_COLOUR },
    { corners: segmentBox(bend, hand, g.arm_width * 0.8), colour: ARM_COLOUR },
  ], "moving");
}

// The agent's own distinctions where the world is: each landmark on a hand–block variable as a
// faint plane where the hand's side would cross it (x_rl = 0: the hand's right side at the
// block's left side), each on a block–edge variable where the block's side would be.
const LANDMARK_REACH = 8;
const HAND_BLOCK_COLOUR = "#2a6fdb";
const BLOCK_EDGE_COLOUR = "#e67e22";

function landmarksAt(step) {
  const rows = state.data.get(scene.runId)?.metrics || [];
  let found = null;
  for (const row of rows) { if (row.step <= step) found = row; else break; }
  return found?.landmarks || {};
}

function landmarkPlanes(geometry, frame, landmarks) {
  const g = geometry;
  const top = g.table_height;
  const half = frame.length / 2;
  const left = frame.x - half;
  const right = frame.x + half;
  const near = frame.y - g.block_depth / 2;
  const far = frame.y + g.block_depth / 2;
  const [tableLeft, tableRight] = g.table_x;
  const tableFar = g.table_y[1];
  const across = (x, y0, y1, colour) => ({ corners: alignedBox([x, (y0 + y1) / 2, top + 0.6],
    [0.03, y1 - y0, 1.2]), colour });
  const along = (y, x0, x1, colour) => ({ corners: alignedBox([(x0 + x1) / 2, y, top + 0.6],
    [x1 - x0, 0.03, 1.2]), colour });
  const planes = [];
  const each = (name, place) => {
    for (const value of landmarks[name] || []) {
      const plane = Math.abs(value) <= LANDMARK_REACH ? place(value) : null;
      if (plane) planes.push(plane);
    }
  };
  // a hand-side plane only where the hand's side can be
  const side = g.hand_size / 2;
  const inX = (x) => x >= g.reach_x[0] - side && x <= g.reach_x[1] + side;
  const inY = (y) => y >= g.reach_y[0] - side && y <= g.reach_y[1] + side;
  const handPlane = (name, place, inside) => each(name, (v) => {
    const plane = place(v);
    return inside(plane.at) ? plane : null;
  });
  handPlane("x_rl", (v) => ({ ...across(left + v, near - 1, far + 1, HAND_BLOCK_COLOUR),
    at: left + v }), inX);
  handPlane("x_lr", (v) => ({ ...across(right + v, near - 1, far + 1, HAND_BLOCK_COLOUR),
    at: right + v }), inX);
  handPlane("y_tb", (v) => ({ ...along(near + v, left - 1, right + 1, HAND_BLOCK_COLOUR),
    at: near + v }), inY);
  // beside the block, so that they read as "where its side would be"
  each("e_l", (v) => across(tableLeft + v, near - 0.5, far + 0.5, BLOCK_EDGE_COLOUR));
  each("e_r", (v) => across(tableRight - v, near - 0.5, far + 0.5, BLOCK_EDGE_COLOUR));
  each("e_t", (v) => along(tableFar - v, left - 0.5, right + 0.5, BLOCK_EDGE_COLOUR));
  const trace = mesh(planes, "landmarks");
  trace.opacity = 0.22;
  return trace;
}

function sceneLayout() {
  const hidden = { visible: false, showspikes: false };
  return {
    margin: { l: 0, r: 0, t: 0, b: 0 },
    showlegend: false,
    uirevision: "scene", // the user's camera survives every frame
    scene: {
      xaxis: { ...hidden, range: [-11, 11] }, yaxis: { ...hidden, range: [-8, 9] },
      zaxis: { ...hidden, range: [-0.5, 14] }, aspectmode: "manual",
      aspectratio: { x: 1.3, y: 1.0, z: 0.85 },
      camera: { eye: { x: 1.12, y: 0.55, z: 0.62 }, center: { x: 0, y: 0.05, z: -0.12 } },
    },
  };
}

// --- the record ------------------------------------------------------------------------------

function chunkStart(step) { return Math.floor(step / SCENE_CHUNK) * SCENE_CHUNK; }

async function loadChunk(start, force = false) {
  if (!force && scene.chunks.has(start)) return scene.chunks.get(start);
  if (scene.loading.has(start)) return scene.loading.get(start);
  const runId = scene.runId;
  const promise = api(`/api/runs/${runId}/scene?start=${start}&count=${SCENE_CHUNK}`)
    .then((data) => {
      if (runId !== scene.runId) return null;
      scene.chunks.set(start, data);
      forgetFarChunks(start);
      noteRange(data);
      return data;
    }).finally(() => scene.loading.delete(start));
  scene.loading.set(start, promise);
  return promise;
}

// A long run played end to end would keep every chunk: keep the nearest few.
const KEEP_CHUNKS = 12;
function forgetFarChunks(near) {
  if (scene.chunks.size <= KEEP_CHUNKS) return;
  const far = [...scene.chunks.keys()].sort((a, b) => Math.abs(b - near) - Math.abs(a - near));
  for (const start of far.slice(0, scene.chunks.size - KEEP_CHUNKS)) scene.chunks.delete(start);
}

function noteRange(data) {
  if (data.first !== null) scene.first = data.first;
  if (data.last !== null) scene.last = data.last;
  const slider = document.getElementById("scene-step");
  slider.min = String(scene.first ?? 0);
  slider.max = String(scene.last ?? 0);
}

function frameAt(step) {
  const chunk = scene.chunks.get(chunkStart(step));
  if (!chunk || !chunk.steps.length) return null;
  let index = step - chunk.steps[0];
  if (chunk.steps[index] !== step) index = chunk.steps.indexOf(step);
  if (index < 0) return null;
  let focus = chunk.focus[0] || [step, "none", []];
  for (const change of chunk.focus) if (change[0] <= step) focus = change;
  const frame = { step, exploration: focus[1], stack: focus[2] };
  for (const key of ["hand_x", "hand_y", "x", "y", "z", "qx", "qy", "qz", "qw", "length",
    "flags"]) frame[key] = chunk[key][index];
  return frame;
}

// A chunk that may have grown since it was fetched (the live run's last one) is fetched again.
function stale(step) {
  const chunk = scene.chunks.get(chunkStart(step));
  return !chunk || !chunk.steps.includes(step);
}

// --- drawing ---------------------------------------------------------------------------------

function exploringText(action) {
  return !action || action === "babble" || action === "none" ? "motor babble" : action;
}

function showFrame(frame) {
  const text = document.getElementById("scene-text");
  const view = document.getElementById("scene-view");
  if (!frame) return;
  const plot = document.getElementById("scene-plot");
  const moving = movingTrace(scene.geometry, frame);
  const shown = document.getElementById("scene-landmarks").checked ? landmarksAt(frame.step) : {};
  const planes = landmarkPlanes(scene.geometry, frame, shown);
  if (!plot.data || plot.data.length !== 3) {
    Plotly.react(plot, [fixedTrace(scene.geometry), moving, planes], sceneLayout(),
      { displaylogo: false, displayModeBar: false, responsive: true });
    requestAnimationFrame(() => Plotly.Plots.resize(plot)); // the panel's final width
  } else {
    const keys = ["x", "y", "z", "i", "j", "k", "facecolor"];
    const update = {};
    for (const key of keys) update[key] = [moving[key], planes[key]];
    Plotly.restyle(plot, update, [1, 2]);
  }
  view.dataset.planes = String(planes.x.length / 8);
  const stack = frame.stack.length ? frame.stack.join(" → ") : "(empty: babbling)";
  text.replaceChildren(
    line("step", frame.step.toLocaleString("en-US")),
    line("exploring", exploringText(frame.exploration)),
    line("plan stack", stack),
    line("block", frame.flags & 1 ? "on the floor (bang)" : frame.flags & 2 ? "new" : "on the table"),
  );
  view.dataset.step = String(frame.step);
  view.dataset.handX = String(frame.hand_x);
  document.getElementById("scene-step").value = String(frame.step);
  document.getElementById("scene-goto").placeholder = frame.step.toLocaleString("en-US");
  scene.drawn = frame.step;
}

function line(label, value) {
  const p = document.createElement("p");
  const b = document.createElement("b");
  b.textContent = `${label} `;
  const span = document.createElement("span");
  span.className = `scene-${label.replace(" ", "-")}`;
  span.textContent = value;
  p.append(b, span);
  return p;
}

async function showStep(step) {
  if (scene.runId === null || scene.last === null) return;
  step = Math.max(scene.first ?? 0, Math.min(scene.last, Math.round(step)));
  scene.step = step;
  if (stale(step)) await loadChunk(chunkStart(step), true).catch(noteError);
  if (scene.step !== step) return; // another step was asked for meanwhile
  const frame = frameAt(step);
  if (frame) showFrame(frame);
  const next = chunkStart(step) + SCENE_CHUNK;
  if (step - chunkStart(step) > SCENE_CHUNK * 0.7 && next <= scene.last && !scene.chunks.has(next)) {
    loadChunk(next).catch(noteError); // play on without a pause
  }
}

function noteError(error) {
  document.getElementById("scene-note").textContent = `the record: ${error.message}`;
}

// --- playing ---------------------------------------------------------------------------------

function rate() {
  if (scene.speed !== "recorded") return Number(scene.speed);
  const rows = state.data.get(scene.runId)?.metrics || [];
  const near = rows.find((row) => row.step >= scene.step && row.steps_per_second);
  return near?.steps_per_second || rows.at(-1)?.steps_per_second || 100 * REAL_TIME;
}

// Playing moves at the chosen speed; following live moves on by itself, at least at the chosen
// speed and faster when far behind the newest recorded step (it catches up in about 2 s).
function tick(now) {
  const moving = scene.playing || scene.follow;
  if (moving && scene.last !== null && now - scene.lastFrame >= FRAME_MS) {
    const elapsed = scene.lastFrame ? Math.min(0.25, (now - scene.lastFrame) / 1000) : 0;
    scene.lastFrame = now;
    const speed = scene.follow ? Math.max(rate(), (scene.last - scene.position) / 2) : rate();
    scene.position = Math.min(scene.last, scene.position + speed * elapsed);
    if (Math.floor(scene.position) !== scene.drawn) showStep(Math.floor(scene.position));
    if (scene.position >= scene.last && !scene.follow) setPlaying(false);
  }
  requestAnimationFrame(tick);
}

function setPlaying(playing) {
  scene.playing = playing;
  scene.lastFrame = 0;
  scene.position = scene.step ?? 0;
  const button = document.getElementById("scene-play");
  button.textContent = playing ? "❚❚ pause" : "▶ play";
  button.setAttribute("aria-pressed", String(playing));
}

function setFollow(follow) {
  scene.follow = follow;
  scene.lastFrame = 0;
  document.getElementById("scene-follow").checked = follow;
  if (follow && scene.last !== null) {
    scene.position = scene.last;
    showStep(scene.last);
  }
}

// Called by the dashboard's poll with the selected run (or null).
async function sceneRefresh(run) {
  const note = document.getElementById("scene-note");
  if (!run) {
    if (scene.runId !== null) {
      Plotly.purge("scene-plot");
      document.getElementById("scene-text").replaceChildren();
      delete document.getElementById("scene-view").dataset.step;
    }
    scene.runId = null;
    note.textContent = "";
    return;
  }
  if (!scene.geometry) scene.geometry = await api("/api/scene/geometry");
  if (run.id !== scene.runId) {
    Object.assign(scene, { runId: run.id, first: null, last: null, step: null, drawn: null });
    scene.chunks.clear();
    scene.loading.clear();
    setPlaying(false);
    setFollow(ACTIVE.has(run.status));
    noteRange(await api(`/api/runs/${run.id}/scene?count=1`));
    if (scene.last !== null) { // a finished run opens at its end
      await showStep(scene.last);
      scene.position = scene.last;
    }
  } else if (ACTIVE.has(run.status) || scene.last === null) {
    const before = scene.last;
    noteRange(await api(`/api/runs/${run.id}/scene?count=1`));
    if (scene.follow && before === null && scene.last !== null) setFollow(true);
  }
  const never = ACTIVE.has(run.status) ? "nothing recorded yet"
    : "no recorded scene (this run was logged before runs recorded one)";
  note.textContent = scene.last === null ? never
    : `recorded steps ${scene.first.toLocaleString("en-US")}–${scene.last.toLocaleString("en-US")}`;
}

function setUpScene() {
  document.getElementById("scene-play").addEventListener("click", () => {
    if (!scene.playing && scene.step !== null && scene.step >= scene.last) showStep(scene.first);
    setPlaying(!scene.playing);
  });
  document.getElementById("scene-step").addEventListener("input", (event) => {
    setFollow(false);
    showStep(Number(event.target.value)).then(() => { scene.position = scene.step; });
  });
  document.getElementById("scene-speed").addEventListener("change", (event) => {
    scene.speed = event.target.value;
  });
  document.getElementById("scene-landmarks").addEventListener("change", () => {
    if (scene.step !== null) { scene.drawn = null; showStep(scene.step); }
  });
  document.getElementById("scene-follow").addEventListener("change", (event) => {
    setFollow(event.target.checked);
  });
  document.getElementById("scene-goto-form").addEventListener("submit", (event) => {
    event.preventDefault();
    const value = document.getElementById("scene-goto").value;
    if (value === "") return;
    setFollow(false);
    showStep(Number(value)).then(() => { scene.position = scene.step; });
  });
  requestAnimationFrame(tick);
}

setUpScene();
