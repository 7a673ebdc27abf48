// The QLAP dashboard: polls the REST API once a second (GET .../metrics?since=STEP) and redraws
// the charts (charts.js), the run table (runs.js), the learned structure (structure.js) and the
// 3D view (view.js: viser's client in a frame). Runs that have ended are fetched once, not
// polled. The selected run, the compare set, the zoom, smoothing, log scale and the view's step
// live in the page's address (?run=5&compare=3,4&zoom=0-20000&smooth=0.6&log=1&step=23000), so
// a reload or a shared link shows the same.
"use strict";

const POLL_MS = 1000;
const IDLE_POLL_MS = 5000;
const ACTIVE = new Set(["created", "running", "stopping"]);
// Only the columns the charts draw: a long run's rows are large (calls_total is left out).
const METRIC_FIELDS = ["step", "dbns", "actions_open", "actions_full", "actions_closed",
  "landmarks", "calls", "bang_action", "bang_calls", "steps_per_second", "block_moved_steps",
  "falls"].join(",");

const state = {
  runs: [],
  selected: null,
  compare: new Set(),
  data: new Map(), // run id -> {metrics: [], evaluations: [], lastStep, lastEvaluation}
  chosenAction: null,
  busy: false,
  refreshes: 0,
  drawnView: null,
  bin: 5000,
  smoothing: 0,
  logScale: false,
  limitMessage: false, // a 429 is shown: cleared once the budget has room again
  zoom: null, // [first, last] step of every step chart, or null (autorange)
  zoomKey: 0,
};

class ApiError extends Error {
  constructor(status, message) {
    super(`${status}: ${message}`);
    this.status = status;
  }
}

async function api(path, options = {}) {
  const response = await fetch(path, options);
  if (response.status === 204) return null;
  const body = await response.json().catch(() => ({}));
  if (!response.ok) {
    const message = body.message || (typeof body.detail === "string" ? body.detail
      : JSON.stringify(body.detail));
    throw new ApiError(response.status, message);
  }
  return body;
}

// --- the address: ?run=ID&compare=ID,ID&zoom=FIRST-LAST ------------------------------------------

function readAddress() {
  const query = new URLSearchParams(location.search);
  const run = Number(query.get("run"));
  if (Number.isInteger(run) && run > 0) state.selected = run;
  for (const id of (query.get("compare") || "").split(",")) {
    if (/^\d+$/.test(id)) state.compare.add(Number(id));
  }
  const zoom = /^(-?\d+)-(-?\d+)$/.exec(query.get("zoom") || "");
  if (zoom) state.zoom = [Number(zoom[1]), Number(zoom[2])];
  const smooth = Number(query.get("smooth"));
  if (query.has("smooth") && smooth >= 0 && smooth <= 0.95) state.smoothing = smooth;
  state.logScale = query.get("log") === "1";
}

function writeAddress() {
  const query = new URLSearchParams(location.search);
  query.delete("token");
  if (state.selected === null) query.delete("run"); else query.set("run", String(state.selected));
  if (state.compare.size) query.set("compare", [...state.compare].sort((a, b) => a - b).join(","));
  else query.delete("compare");
  if (state.zoom) query.set("zoom", state.zoom.join("-")); else query.delete("zoom");
  if (state.smoothing) query.set("smooth", String(state.smoothing)); else query.delete("smooth");
  if (state.logScale) query.set("log", "1"); else query.delete("log");
  if (state.selected !== view.runId && view.runId !== null) query.delete("step");
  const search = query.toString().replaceAll("%2C", ",");
  const next = search ? `?${search}` : location.pathname;
  if (`${location.search}` !== (search ? `?${search}` : "")) history.replaceState(null, "", next);
}

function select(runId) {
  state.selected = runId;
  state.chosenAction = null;
  writeAddress();
  renderRuns();
  refresh();
}

function toggleCompare(runId, on) {
  if (on) state.compare.add(runId); else state.compare.delete(runId);
  writeAddress();
  refresh();
}

// --- the start form -----------------------------------------------------------------------

async function setUpForm() {
  const { hideable } = await api("/api/variables");
  const fieldset = document.getElementById("hidden-vars");
  for (const name of hideable) {
    const label = document.createElement("label");
    const box = document.createElement("input");
    box.type = "checkbox";
    box.name = "hidden";
    box.value = name;
    label.append(box, ` ${name}`);
    fieldset.append(label);
  }
  document.getElementById("start-form").addEventListener("submit", startRun);
  document.getElementById("pace-select").addEventListener("change", changePace);
}

function formConfig(form) {
  const data = new FormData(form);
  const number = (name) => (data.get(name) === "" || data.get(name) === null ? null
    : Number(data.get(name)));
  const config = {
    seed: Number(data.get("seed")),
    steps: Number(data.get("steps")),
    action_choice: data.get("action_choice"),
    hidden: data.getAll("hidden"),
    evaluate_every: number("evaluate_every"),
    episode_end: data.get("episode_end") || "task",
  };
  if (data.get("name")) config.name = data.get("name");
  if (number("reveal_at") !== null) config.reveal_at = number("reveal_at");
  if (number("pace") !== null) config.pace = number("pace");
  const params = (data.get("params") || "").trim();
  if (params) {
    try {
      config.params = JSON.parse(params);
    } catch (error) {
      throw new Error(`parameters: not JSON (${error.message})`);
    }
  }
  return config;
}

async function startRun(event) {
  event.preventDefault();
  try {
    const run = await api("/api/runs", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify(formConfig(event.target)),
    });
    showMessage(`started run ${run.id}`, true);
    select(run.id);
  } catch (error) {
    showMessage(error.message);
    state.limitMessage = error.status === 429;
  }
}

function showMessage(text, ok = false, id = "form-message") {
  const message = document.getElementById(id);
  message.textContent = text;
  message.className = "message" + (ok ? " ok" : "");
}

async function changePace(event) {
  const value = event.target.value;
  try {
    await api(`/api/runs/${state.selected}/pace`, {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ pace: value === "" ? null : Number(value) }),
    });
    showMessage("", true, "pace-message");
  } catch (error) {
    showMessage(error.message, false, "pace-message");
  }
}

// A "too many runs" message goes once the process budget has room again.
async function clearStaleLimit() {
  if (!state.limitMessage) return;
  const health = await api("/api/health");
  if (health.processes < health.max_processes) {
    state.limitMessage = false;
    showMessage("");
  }
}

// --- polling ------------------------------------------------------------------------------

async function refresh() {
  if (state.busy) return;
  state.busy = true;
  try {
    state.runs = await api("/api/runs");
    const ids = new Set(state.runs.map((run) => run.id));
    if (state.selected === null || !ids.has(state.selected)) {
      const own = state.runs.find((run) => run.study_id == null) || state.runs[0];
      state.selected = own ? own.id : null;
    }
    for (const id of [...state.compare]) if (!ids.has(id)) state.compare.delete(id);
    writeAddress();
    renderRuns();
    const grown = await Promise.all(watchedIds().map(fetchRunData));
    const view = JSON.stringify([state.selected, [...state.compare].sort(), state.chosenAction,
      state.runs.map((run) => [run.id, run.status, run.name])]);
    if (grown.some(Boolean) || view !== state.drawnView) {
      draw(); // redrawing the charts is the costly part: only when something changed
      state.drawnView = view;
    } else {
      drawSelected();
    }
    // each panel reports its own trouble: one failing must not stop the others
    viewRefresh(selectedRun());
    await Promise.all([
      structureRefresh(selectedRun()).catch((error) => {
        document.getElementById("structure-note").textContent = error.message;
      }), clearStaleLimit().catch(() => {})]);
    state.refreshes += 1;
    document.body.dataset.refreshes = String(state.refreshes);
    document.body.dataset.error = "";
  } catch (error) {
    document.getElementById("selected-status").textContent =
      `cannot reach the server: ${error.message}`;
    document.body.dataset.error = error.message;
  } finally {
    state.busy = false;
  }
}

function watchedIds() {
  const ids = new Set(state.compare);
  if (state.selected !== null) ids.add(state.selected);
  return [...ids];
}

// A run that has ended is read once (everything it logged), then not again.
async function fetchRunData(runId) {
  if (!state.data.has(runId)) {
    state.data.set(runId, { metrics: [], evaluations: [], lastStep: -1, lastEvaluation: -1,
      complete: false });
  }
  const entry = state.data.get(runId);
  const run = state.runs.find((row) => row.id === runId);
  const ended = run !== undefined && !ACTIVE.has(run.status);
  if (entry.complete && ended) return false;
  const [metrics, evaluations] = await Promise.all([
    api(`/api/runs/${runId}/metrics?since=${entry.lastStep}&fields=${METRIC_FIELDS}`),
    api(`/api/runs/${runId}/evaluations?since=${entry.lastEvaluation}`),
  ]);
  if (metrics.length) {
    entry.metrics.push(...metrics);
    entry.lastStep = metrics[metrics.length - 1].step;
  }
  if (evaluations.length) {
    entry.evaluations.push(...evaluations);
    entry.lastEvaluation = evaluations[evaluations.length - 1].step;
  }
  entry.complete = ended; // its status was read before these rows: they are all it logged
  return metrics.length > 0 || evaluations.length > 0;
}

// --- the selected run -----------------------------------------------------------------------

function selectedRun() {
  return state.runs.find((run) => run.id === state.selected) || null;
}

function drawSelected() {
  const run = selectedRun();
  const title = document.getElementById("selected-title");
  const status = document.getElementById("selected-status");
  const links = document.getElementById("selected-links");
  const pace = document.getElementById("selected-pace");
  if (!run) {
    title.textContent = "No run selected";
    status.textContent = "Start a run with the form on the left.";
    links.replaceChildren();
    pace.hidden = true;
    return;
  }
  const config = run.config || {};
  title.textContent = `Run ${runLabel(run)}: ${run.status}`;
  const hidden = (config.hidden || []).length ? `, hidden ${config.hidden.join(", ")}` : "";
  const reveal = config.reveal_at ? ` until step ${config.reveal_at.toLocaleString("en-US")}` : "";
  const oneStroke = config.episode_end === "moved" ? ", one-stroke evaluation episodes" : "";
  status.textContent = `seed ${config.seed}, ${(config.params || {}).action_choice || config.action_choice} action choice${hidden}` +
    `${reveal}${oneStroke}; step ${run.step.toLocaleString("en-US")} of ` +
    `${(run.steps || 0).toLocaleString("en-US")}` +
    (run.error ? ` — ${run.error.split("\n")[0]}` : "");
  pace.hidden = !ACTIVE.has(run.status) || run.study_id != null;
  const select = document.getElementById("pace-select");
  if (document.activeElement !== select) select.value = run.pace ? String(run.pace) : "";
  if (links.dataset.run !== String(run.id)) {
    links.dataset.run = String(run.id);
    links.innerHTML = `export: <a href="/api/runs/${run.id}/export.csv">metrics CSV</a> · ` +
      `<a href="/api/runs/${run.id}/export.csv?table=evaluations">evaluations CSV</a> · ` +
      `<a href="/api/runs/${run.id}/export.json">everything as JSON</a>`;
  }
}

// Every second while a run goes; every IDLE_POLL_MS (for new runs) while none does.
async function poll() {
  const started = performance.now();
  await refresh();
  const going = state.runs.some((run) => ACTIVE.has(run.status));
  const every = going ? POLL_MS : IDLE_POLL_MS;
  setTimeout(poll, Math.max(0, every - (performance.now() - started)));
}

function startDashboard() {
  readAddress();
  setUpCharts();
  setUpRuns();
  setUpForm().catch((error) => showMessage(error.message));
  poll();
}
