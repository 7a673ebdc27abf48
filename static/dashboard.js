// The QLAP dashboard: polls the REST API once a second (GET .../metrics?since=STEP) and redraws
// the charts with Plotly.react; a constant layout.uirevision keeps the user's zoom and pan.
"use strict";

const POLL_MS = 1000;
const ACTIVE = new Set(["created", "running", "stopping"]);
const COLOURS = ["#2a6fdb", "#e67e22", "#27ae60", "#8e44ad", "#c0392b", "#16a085", "#7f8c8d"];
const PLOT_CONFIG = { responsive: true, displaylogo: false };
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
  viserUrl: null,
  busy: false,
  refreshes: 0,
  drawnView: null,
  bin: 5000,
};

async function api(path, options = {}) {
  const response = await fetch(path, options);
  if (response.status === 204) return null;
  const body = await response.json().catch(() => ({}));
  if (!response.ok) {
    const message = body.message || (typeof body.detail === "string" ? body.detail
      : JSON.stringify(body.detail));
    throw new Error(`${response.status}: ${message}`);
  }
  return body;
}

// --- the run list -------------------------------------------------------------------------

function runLabel(run) {
  return run.name ? `#${run.id} ${run.name}` : `#${run.id}`;
}

function renderRuns() {
  const body = document.querySelector("#runs tbody");
  body.replaceChildren(...state.runs.map(runRow));
}

function runRow(run) {
  const row = document.createElement("tr");
  row.className = "run" + (run.id === state.selected ? " selected" : "");
  row.dataset.runId = run.id;
  const compare = document.createElement("input");
  compare.type = "checkbox";
  compare.checked = state.compare.has(run.id);
  compare.title = "overlay this run on the comparison charts";
  compare.addEventListener("click", (event) => {
    event.stopPropagation();
    if (compare.checked) state.compare.add(run.id); else state.compare.delete(run.id);
    refresh();
  });
  const steps = run.steps ? ` / ${run.steps.toLocaleString()}` : "";
  row.append(cell(compare), cell(runLabel(run)),
    cell(run.status, `status-${run.status}`), cell(`${run.step.toLocaleString()}${steps}`),
    cell(runButton(run)));
  if (run.error) row.title = run.error;
  row.addEventListener("click", () => select(run.id));
  return row;
}

function cell(content, className) {
  const td = document.createElement("td");
  if (className) td.className = className;
  if (content instanceof Node) td.append(content); else td.textContent = content;
  return td;
}

const RESUMABLE = new Set(["interrupted", "failed", "stopped"]);

// stop (going), resume (interrupted, failed or stopped: from its last checkpoint, same row) and
// delete (ended; a study's agents go with their study, so they have none)
function runButton(run) {
  const span = document.createElement("span");
  const active = ACTIVE.has(run.status);
  if (active) span.append(actionButton(run, "stop", " danger"));
  if (!active && RESUMABLE.has(run.status) && run.study_id == null) {
    span.append(actionButton(run, "resume", ""));
  }
  if (!active && run.study_id == null) span.append(actionButton(run, "delete", ""));
  return span;
}

function actionButton(run, action, extraClass) {
  const button = document.createElement("button");
  button.className = "small" + extraClass;
  button.textContent = action;
  button.dataset.action = action;
  button.addEventListener("click", async (event) => {
    event.stopPropagation();
    button.disabled = true;
    try {
      if (action === "delete") await api(`/api/runs/${run.id}`, { method: "DELETE" });
      else await api(`/api/runs/${run.id}/${action}`, { method: "POST" });
      // deleted, or resumed (its rows after the checkpoint are logged again): fetch afresh
      if (action !== "stop") state.data.delete(run.id);
      if (action === "delete") state.compare.delete(run.id);
      if (action === "delete" && state.selected === run.id) state.selected = null;
    } catch (error) {
      showMessage(error.message);
    }
    refresh();
  });
  return button;
}

function select(runId) {
  state.selected = runId;
  state.chosenAction = null;
  renderRuns();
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
}

function formConfig(form) {
  const data = new FormData(form);
  const config = {
    seed: Number(data.get("seed")),
    steps: Number(data.get("steps")),
    action_choice: data.get("action_choice"),
    hidden: data.getAll("hidden"),
    evaluate_every: data.get("evaluate_every") === "" ? null : Number(data.get("evaluate_every")),
    episode_end: data.get("episode_end") || "task",
  };
  if (data.get("name")) config.name = data.get("name");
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
    state.selected = run.id;
    await refresh();
  } catch (error) {
    showMessage(error.message);
  }
}

function showMessage(text, ok = false) {
  const message = document.getElementById("form-message");
  message.textContent = text;
  message.className = "message" + (ok ? " ok" : "");
}

// --- polling ------------------------------------------------------------------------------

async function refresh() {
  if (state.busy) return;
  state.busy = true;
  try {
    state.runs = await api("/api/runs");
    const ids = new Set(state.runs.map((run) => run.id));
    if (state.selected === null || !ids.has(state.selected)) {
      state.selected = state.runs.length ? state.runs[0].id : null;
    }
    for (const id of [...state.compare]) if (!ids.has(id)) state.compare.delete(id);
    renderRuns();
    const grown = await Promise.all(watchedIds().map(fetchRunData));
    const view = JSON.stringify([state.selected, [...state.compare].sort(), state.chosenAction,
      state.runs.map((run) => [run.id, run.status, run.name])]);
    if (grown.some(Boolean) || view !== state.drawnView) {
      draw();  // redrawing eight charts is the costly part: only when something changed
      state.drawnView = view;
    } else {
      drawSelected();
    }
    state.refreshes += 1;
    document.body.dataset.refreshes = String(state.refreshes);
  } catch (error) {
    document.getElementById("selected-status").textContent = `cannot reach the server: ${error.message}`;
  } finally {
    state.busy = false;
  }
}

function watchedIds() {
  const ids = new Set(state.compare);
  if (state.selected !== null) ids.add(state.selected);
  return [...ids];
}

async function fetchRunData(runId) {
  if (!state.data.has(runId)) {
    state.data.set(runId, { metrics: [], evaluations: [], lastStep: -1, lastEvaluation: -1 });
  }
  const entry = state.data.get(runId);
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
  return metrics.length > 0 || evaluations.length > 0;
}

// --- drawing ------------------------------------------------------------------------------

function selectedRun() {
  return state.runs.find((run) => run.id === state.selected) || null;
}

function layout(title, extra = {}) {
  return {
    title: { text: title, font: { size: 14 } },
    margin: { l: 55, r: 10, t: 34, b: 70 },
    xaxis: { title: { text: "step", standoff: 4 } },
    legend: { orientation: "h", y: -0.32 },
    uirevision: `run-${state.selected}`,
    ...extra,
  };
}

function emptyNote(text) {
  return { annotations: [{ text, xref: "paper", yref: "paper", x: 0.5, y: 0.5,
    showarrow: false, font: { color: "#5b6474", size: 13 } }] };
}

function hasPoints(traces) {
  return traces.some((trace) => trace.x.length > 0);
}

function draw() {
  drawSelected();
  const run = selectedRun();
  const rows = run ? state.data.get(run.id)?.metrics || [] : [];
  const steps = rows.map((row) => row.step);
  drawOverlay("chart-dbns", "DBNs", (m) => m.dbns, "DBNs");
  Plotly.react("chart-actions", actionTraces(rows, steps),
    layout("Actions: open, full, closed", { yaxis: { title: { text: "actions" } } }), PLOT_CONFIG);
  Plotly.react("chart-landmarks", landmarkCountTraces(rows, steps),
    layout("Landmarks per variable", { yaxis: { title: { text: "landmarks" } } }), PLOT_CONFIG);
  Plotly.react("chart-landmark-lines", landmarkLineTraces(rows),
    layout("Landmark positions (latest)", { xaxis: { title: { text: "value" } }, showlegend: false }),
    PLOT_CONFIG);
  drawCalls(rows, steps);
  drawOverlay("chart-bang", "Calls of qa(bang, 1)", bangCalls, binTitle(),
    "qa(bang, 1) does not exist yet", true);
  drawRewards();
  drawOverlay("chart-block", "Steps on which the block moved (so far)",
    (m) => m.block_moved_steps ?? null, "steps");
  drawOverlay("chart-speed", "Steps per second", (m) => m.steps_per_second, "steps/s");
}

function drawSelected() {
  const run = selectedRun();
  const title = document.getElementById("selected-title");
  const status = document.getElementById("selected-status");
  const links = document.getElementById("selected-links");
  if (!run) {
    title.textContent = "No run selected";
    status.textContent = "Start a run with the form on the left.";
    links.replaceChildren();
    setViser(null, null);
    return;
  }
  const config = run.config || {};
  title.textContent = `Run ${runLabel(run)}: ${run.status}`;
  const hidden = (config.hidden || []).length ? `, hidden ${config.hidden.join(", ")}` : "";
  const oneStroke = config.episode_end === "moved" ? ", one-stroke evaluation episodes" : "";
  status.textContent = `seed ${config.seed}, ${config.action_choice} action choice${hidden}` +
    `${oneStroke}; ` +
    `step ${run.step.toLocaleString()} of ${(run.steps || 0).toLocaleString()}; ` +
    `updated ${new Date().toLocaleTimeString()}` + (run.error ? ` — ${run.error.split("\n")[0]}` : "");
  links.innerHTML = `export: <a href="/api/runs/${run.id}/export.csv">metrics CSV</a> · ` +
    `<a href="/api/runs/${run.id}/export.csv?table=evaluations">evaluations CSV</a> · ` +
    `<a href="/api/runs/${run.id}/export.json">everything as JSON</a> · ` +
    `structure: <a href="/api/runs/${run.id}/landmarks">landmarks</a> · ` +
    `<a href="/api/runs/${run.id}/actions">actions</a> · <a href="/api/runs/${run.id}/dbns">DBNs</a>`;
  setViser(run.viser_url, run);
}

// The 3D view renders WebGL continuously; served from the same site as this page, Chromium puts
// it in this page's renderer thread, where it delays the charts' updates. Naming the other of
// 127.0.0.1 / localhost makes it cross-site, so it gets a renderer process of its own.
function crossSite(url) {
  const view = new URL(url);
  if (view.hostname === location.hostname) {
    if (location.hostname === "127.0.0.1") view.hostname = "localhost";
    else if (location.hostname === "localhost") view.hostname = "127.0.0.1";
  }
  return view.toString();
}

function setViser(url, run) {
  const frame = document.getElementById("viser");
  const note = document.getElementById("viser-note");
  if (url !== state.viserUrl) {
    frame.src = url ? crossSite(url) : "about:blank";
    state.viserUrl = url;
  }
  if (url) note.textContent = `live at ${url}`;
  else if (run && ACTIVE.has(run.status)) note.textContent = "the 3D view is starting …";
  else note.textContent = run ? "the 3D view lives only while its run is going" : "";
}

function overlayIds() {
  const ids = watchedIds();
  return ids.sort((a, b) => (a === state.selected ? -1 : b === state.selected ? 1 : a - b));
}

function runName(runId) {
  const run = state.runs.find((r) => r.id === runId);
  return run ? runLabel(run) : `#${runId}`;
}

function drawOverlay(id, title, value, yTitle, missing = null, bin = false) {
  const traces = overlayIds().map((runId, index) => {
    const rows = (state.data.get(runId)?.metrics || []).filter((row) => value(row) !== null);
    const points = bin ? binned(rows, value) : { x: rows.map((row) => row.step), y: rows.map(value) };
    return {
      ...points, name: runName(runId), mode: bin ? "lines+markers" : "lines",
      line: { color: COLOURS[index % COLOURS.length] },
    };
  });
  const note = !hasPoints(traces) ? emptyNote(missing || "no data yet") : {};
  Plotly.react(id, traces, layout(title, { yaxis: { title: { text: yTitle } }, ...note }),
    PLOT_CONFIG);
}

function actionTraces(rows, steps) {
  const series = [["closed", "#27ae60"], ["full", "#e67e22"], ["open", "#2a6fdb"]];
  return series.map(([name, colour]) => ({
    x: steps, y: rows.map((row) => row[`actions_${name}`]), name, stackgroup: "actions",
    mode: "lines", line: { color: colour },
  }));
}

function landmarkCountTraces(rows, steps) {
  const variables = new Set();
  for (const row of rows) Object.keys(row.landmarks || {}).forEach((v) => variables.add(v));
  return [...variables].sort().map((variable) => ({
    x: steps, y: rows.map((row) => (row.landmarks?.[variable] || []).length), name: variable,
    mode: "lines",
  }));
}

function landmarkLineTraces(rows) {
  const latest = rows.length ? rows[rows.length - 1].landmarks || {} : {};
  const variables = Object.keys(latest).sort();
  const x = [];
  const y = [];
  for (const variable of variables) {
    for (const value of latest[variable]) { x.push(value); y.push(variable); }
  }
  return [{ x, y, mode: "markers", type: "scatter", marker: { size: 9, symbol: "line-ns-open",
    line: { width: 2 } }, hovertemplate: "%{y} = %{x:.3f}<extra></extra>" }];
}

function actionNames(rows) {
  const names = new Set();
  for (const row of rows) Object.keys(row.calls || {}).forEach((n) => names.add(n));
  return [...names].sort();
}

function drawCalls(rows, steps) {
  const select = document.getElementById("calls-action");
  const names = actionNames(rows);
  if (state.chosenAction === null || !names.includes(state.chosenAction)) {
    state.chosenAction = names.find((n) => /x_rl|x_lr|y_tb/.test(n) && !/^u_/.test(n))
      || names[0] || null;
  }
  if ([...select.options].map((o) => o.value).join() !== names.join()) {
    select.replaceChildren(...names.map((name) => new Option(name, name)));
  }
  if (state.chosenAction) select.value = state.chosenAction;
  const action = state.chosenAction;
  const calls = (kind) => (row) => (action && row.calls?.[action]?.[kind]) || 0;
  Plotly.react("chart-calls", [
    { ...binned(rows, calls("exploration")), name: "exploration", mode: "lines+markers" },
    { ...binned(rows, calls("subaction")), name: "subaction", mode: "lines+markers" },
  ], layout(action ? `Calls of ${action}` : "Calls (no actions yet)",
    { yaxis: { title: { text: binTitle() } } }), PLOT_CONFIG);
}

// Sums of value(row) over bins of state.bin steps, each plotted at its bin's last step: calls
// per logging interval are few and noisy; the paper's Figs. 4 and 5 count over longer spans.
function binned(rows, value) {
  const sums = new Map();
  for (const row of rows) {
    const y = value(row);
    if (y === null || y === undefined) continue;
    const end = Math.ceil(row.step / state.bin) * state.bin;
    sums.set(end, (sums.get(end) || 0) + y);
  }
  const x = [...sums.keys()].sort((a, b) => a - b);
  return { x, y: x.map((end) => sums.get(end)) };
}

function binTitle() {
  return `calls per ${state.bin.toLocaleString()} steps`;
}

function bangCalls(row) {
  // null until the action qa(bang, true) exists: nothing to plot before then.
  return row.bang_action ? row.bang_calls : null;
}

function evaluationNote(row) {
  // Whether the skill itself ran: babbling episodes are the baseline's (paired evaluation).
  if (row.called_episodes === null || row.called_episodes === undefined) return "";
  const paired = row.paired_difference === null || row.paired_difference === undefined ? ""
    : `; own − random by episode ${row.paired_difference.toFixed(2)} ± ` +
      `${(row.paired_stderr || 0).toFixed(2)}`;
  return `qa(bang, 1) called in ${row.called_episodes} of ${row.episodes} episodes${paired}`;
}

function drawRewards() {
  const traces = [];
  overlayIds().forEach((runId, index) => {
    const rows = state.data.get(runId)?.evaluations || [];
    const colour = COLOURS[index % COLOURS.length];
    const steps = rows.map((row) => row.step);
    traces.push({
      x: steps, y: rows.map((row) => row.mean_reward), name: runName(runId), mode: "lines+markers",
      line: { color: colour }, error_y: { type: "data", array: rows.map((row) => row.stderr || 0),
        visible: true },
      text: rows.map(evaluationNote), hovertemplate: "step %{x}: %{y:.2f}<br>%{text}<extra></extra>",
    });
    traces.push({
      x: steps, y: rows.map((row) => row.baseline_mean_reward), name: `${runName(runId)} random`,
      mode: "lines", line: { color: colour, dash: "dash" },
    });
  });
  const run = selectedRun();
  const never = run && !run.config?.evaluate_every;
  const note = hasPoints(traces) ? {} : emptyNote(never ? "this run is not evaluated"
    : `first evaluation at step ${(run?.config?.evaluate_every || 0).toLocaleString()}`);
  Plotly.react("chart-reward", traces, layout("Evaluation reward (mean ± s.e.)",
    { yaxis: { title: { text: "reward" } }, ...note }), PLOT_CONFIG);
}

document.getElementById("calls-bin").addEventListener("change", (event) => {
  state.bin = Number(event.target.value);
  draw();
});

document.getElementById("calls-action").addEventListener("change", (event) => {
  state.chosenAction = event.target.value;
  draw();
});

// --- why no model (GET /api/runs/{id}/pairs) ---------------------------------------------------

async function askPairs(event) {
  event.preventDefault();
  const message = document.getElementById("pairs-message");
  const body = document.querySelector("#pairs-table tbody");
  if (state.selected === null) {
    message.textContent = "select a run first";
    message.className = "message";
    return;
  }
  const query = new URLSearchParams({
    consequent: document.getElementById("pairs-consequent").value.trim(),
    min_successes: document.getElementById("pairs-min").value || "0",
    top: "15",
  });
  message.textContent = "reading the latest checkpoint…";
  message.className = "message ok";
  try {
    const answer = await api(`/api/runs/${state.selected}/pairs?${query}`);
    body.replaceChildren(...answer.pairs.map(pairRow));
    message.textContent = `${answer.pairs_found} pairs in the checkpoint at step ${answer.step}` +
      (answer.pairs_found > answer.pairs.length ? `, the ${answer.pairs.length} most probable` : "");
  } catch (error) {
    body.replaceChildren();
    message.textContent = error.message;
    message.className = "message";
  }
}

function pairRow(pair) {
  const row = document.createElement("tr");
  row.append(
    cell(`${pair.antecedent} ⇒ ${pair.consequent}${pair.side ? ` (${pair.side})` : ""}`),
    cell(String(pair.n_antecedent), "number"),
    cell(String(pair.n_pair), "number"),
    cell(pair.probability.toFixed(2), "number"),
    cell(pair.base_probability.toFixed(4), "number"),
    cell(pair.verdict),
  );
  return row;
}

document.getElementById("pairs-form").addEventListener("submit", askPairs);

// --- the chain to qa(bang, 1) (GET /api/runs/{id}/ladder) ----------------------------------------

async function askLadder() {
  const message = document.getElementById("ladder-message");
  const body = document.querySelector("#ladder-table tbody");
  if (state.selected === null) {
    message.textContent = "select a run first";
    message.className = "message";
    return;
  }
  message.textContent = "reading the latest checkpoint…";
  message.className = "message ok";
  try {
    const answer = await api(`/api/runs/${state.selected}/ladder`);
    body.replaceChildren(...answer.links.map(ladderRow));
    message.textContent = `the checkpoint at step ${answer.step}: ${answer.dbns} DBNs, ` +
      `${answer.plans} plans; ` + (answer.first_broken ? `first broken link: ${answer.first_broken}`
        : "every link holds") + (answer.task.exists ? `; qa(bang, 1) is ${answer.task.status}`
        : "; no qa(bang, 1) yet");
  } catch (error) {
    body.replaceChildren();
    message.textContent = error.message;
    message.className = "message";
  }
}

function ladderWorld(world) {
  if (!world) return "–";
  if (world.true_levels) {
    return Object.entries(world.true_levels).map(([k, v]) => `${k} at ${v.join(" and ")}`).join("; ");
  }
  const p = world.probability === null ? "–" : world.probability.toFixed(2);
  return `${world.followed} of ${world.causes} (${p})`;
}

function ladderAgent(link) {
  const found = link.agent;
  if (!found) return "no model";
  if (!found.text) {
    return Object.entries(found).map(([name, row]) => `${name}: ` + row.levels.map(
      (l) => `${l.true} → ${l.nearest === null ? "none" : l.nearest}${l.found ? " ✓" : ""}`).join(", ")
    ).join("; ");
  }
  const plan = found.plan ? `, a plan (${found.plan.successes} of ${found.plan.attempts})` : ", no plan";
  return `${found.text} brel ${found.brel.toFixed(2)} over ${found.trials} trials${plan}`;
}

function ladderRow(link) {
  const row = document.createElement("tr");
  row.append(cell(link.name), cell(ladderWorld(link.world)), cell(ladderAgent(link)),
    cell(link.holds ? "holds" : "broken"));
  return row;
}

document.getElementById("ladder-button").addEventListener("click", askLadder);
setUpForm().catch((error) => showMessage(error.message));
async function poll() {
  const started = performance.now();
  await refresh();
  document.body.dataset.refreshMs = String(Math.round(performance.now() - started));  // tests
  setTimeout(poll, Math.max(0, POLL_MS - (performance.now() - started)));
}

poll();
