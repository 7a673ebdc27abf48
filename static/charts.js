// The dashboard's charts: every chart overlays the compared runs, with the smoothing and log
// scale chosen above them. Plotly.react redraws; a constant layout.uirevision keeps the zoom.
"use strict";

const COLOURS = ["#2a6fdb", "#e67e22", "#27ae60", "#8e44ad", "#c0392b", "#16a085", "#7f8c8d"];
const BASELINE_COLOUR = "#444";
// Plotly's "send data to the cloud" / Chart Studio buttons are off: nothing leaves this machine.
const PLOT_CONFIG = { responsive: true, displaylogo: false, showSendToCloud: false,
  showEditInChartStudio: false, modeBarButtonsToRemove: ["sendDataToCloud"] };

// linearOnly: charts whose y may be negative or is not a count (reward, landmark positions)
// A zoom on one step axis is the zoom of every step chart, and is kept in the address
// (&zoom=A-B); uirevision changes only with the run, the scale or a new zoom, so redraws with
// new rows keep whatever the user did.
function layout(title, extra = {}) {
  const { linearOnly, yaxis = {}, xaxis, ...rest } = extra;
  const y = { ...yaxis };
  if (state.logScale && !linearOnly) y.type = "log";
  const x = xaxis || { title: { text: "step", standoff: 4 },
    ...(state.zoom ? { range: state.zoom } : {}) };
  return {
    title: { text: title, font: { size: 14 } },
    margin: { l: 55, r: 10, t: 34, b: 60 },
    legend: { orientation: "h", y: -0.3 },
    hovermode: "x unified", // hover reads every compared run at one step
    uirevision: `run-${state.selected}-${state.logScale}-${state.zoomKey}`,
    ...rest,
    xaxis: x,
    yaxis: y,
  };
}

function plot(id, traces, chartLayout) {
  Plotly.react(id, traces, chartLayout, PLOT_CONFIG);
  const element = document.getElementById(id);
  if (element.dataset.zoomWatched || id === "chart-landmark-lines") return;
  element.dataset.zoomWatched = "1";
  element.on("plotly_relayout", (change) => {
    if (change["xaxis.autorange"]) setZoom(null);
    else if (change["xaxis.range[0]"] !== undefined) {
      setZoom([change["xaxis.range[0]"], change["xaxis.range[1]"]]);
    } else if (Array.isArray(change["xaxis.range"])) setZoom(change["xaxis.range"]);
  });
}

function setZoom(range) {
  const next = range ? range.map((v) => Math.round(Number(v))) : null;
  if (JSON.stringify(next) === JSON.stringify(state.zoom)) return;
  state.zoom = next;
  state.zoomKey += 1;
  writeAddress();
  draw();
}

function emptyNote(text) {
  return { annotations: [{ text, xref: "paper", yref: "paper", x: 0.5, y: 0.5,
    showarrow: false, font: { color: "#5b6474", size: 13 } }] };
}

function hasPoints(traces) {
  return traces.some((trace) => trace.x.length > 0);
}

// TensorBoard's smoothing: an exponential moving average, debiased at the start.
function smooth(values) {
  const weight = state.smoothing;
  if (!weight) return values;
  let last = 0;
  let count = 0;
  return values.map((value) => {
    if (value === null || value === undefined || Number.isNaN(value)) return value;
    last = last * weight + (1 - weight) * value;
    count += 1;
    return last / (1 - weight ** count);
  });
}

function overlayIds() {
  const ids = watchedIds();
  return ids.sort((a, b) => (a === state.selected ? -1 : b === state.selected ? 1 : a - b));
}

function runName(runId) {
  const run = state.runs.find((r) => r.id === runId);
  return run ? runLabel(run) : `#${runId}`;
}

function colourOf(index) { return COLOURS[index % COLOURS.length]; }

function draw() {
  drawSelected();
  const run = selectedRun();
  const rows = run ? state.data.get(run.id)?.metrics || [] : [];
  drawOverlay("chart-dbns", "DBNs", (m) => m.dbns, "DBNs");
  if (rows.length && !document.body.dataset.firstChart) { // when the first chart had data
    document.body.dataset.firstChart = String(Math.round(performance.now()));
  }
  drawActions(rows);
  drawLandmarkCounts(rows);
  drawLandmarkLines();
  drawCalls(rows);
  drawOverlay("chart-bang", "Calls of qa(bang, 1)", bangCalls, binTitle(),
    "qa(bang, 1) does not exist yet", true);
  drawRewards();
  drawOverlay("chart-block", "Steps on which the block moved (so far)",
    (m) => m.block_moved_steps ?? null, "steps");
  drawOverlay("chart-speed", "Steps per second", (m) => m.steps_per_second, "steps/s");
}

function drawOverlay(id, title, value, yTitle, missing = null, bin = false) {
  const traces = overlayIds().map((runId, index) => {
    const rows = (state.data.get(runId)?.metrics || []).filter((row) => value(row) !== null);
    const points = bin ? binned(rows, value) : { x: rows.map((row) => row.step), y: rows.map(value) };
    return { x: points.x, y: smooth(points.y), name: runName(runId),
      mode: bin ? "lines+markers" : "lines", line: { color: colourOf(index) } };
  });
  const note = !hasPoints(traces) ? emptyNote(missing || "no data yet") : {};
  plot(id, traces, layout(title, { yaxis: { title: { text: yTitle } }, ...note }));
}

function drawActions(rows) {
  const steps = rows.map((row) => row.step);
  const series = [["closed", "#27ae60"], ["full", "#e67e22"], ["open", "#2a6fdb"]];
  const traces = series.map(([name, colour]) => ({
    x: steps, y: smooth(rows.map((row) => row[`actions_${name}`])), name,
    stackgroup: state.logScale ? undefined : "actions", mode: "lines", line: { color: colour },
  }));
  overlayIds().slice(1).forEach((runId, index) => {
    const other = state.data.get(runId)?.metrics || [];
    traces.push({ x: other.map((row) => row.step), y: smooth(other.map((row) => row.actions_closed)),
      name: `${runName(runId)} closed`, mode: "lines",
      line: { color: colourOf(index + 1), dash: "dot" } });
  });
  plot("chart-actions", traces,
    layout("Actions: open, full, closed", { yaxis: { title: { text: "actions" } } }));
}

function drawLandmarkCounts(rows) {
  const steps = rows.map((row) => row.step);
  const variables = new Set();
  for (const row of rows) Object.keys(row.landmarks || {}).forEach((v) => variables.add(v));
  const traces = [...variables].sort().map((variable) => ({
    x: steps, y: smooth(rows.map((row) => (row.landmarks?.[variable] || []).length)),
    name: variable, mode: "lines",
  }));
  overlayIds().slice(1).forEach((runId, index) => {
    const other = state.data.get(runId)?.metrics || [];
    traces.push({ x: other.map((row) => row.step), y: smooth(other.map((row) =>
      Object.values(row.landmarks || {}).reduce((sum, values) => sum + values.length, 0))),
    name: `${runName(runId)} all`, mode: "lines", line: { color: colourOf(index + 1), dash: "dot" } });
  });
  plot("chart-landmarks", traces,
    layout("Landmarks per variable", { yaxis: { title: { text: "landmarks" } } }));
}

function drawLandmarkLines() {
  const traces = overlayIds().map((runId, index) => {
    const rows = state.data.get(runId)?.metrics || [];
    const latest = rows.length ? rows[rows.length - 1].landmarks || {} : {};
    const x = [];
    const y = [];
    for (const variable of Object.keys(latest).sort()) {
      for (const value of latest[variable]) { x.push(value); y.push(variable); }
    }
    return { x, y, mode: "markers", type: "scatter", name: runName(runId),
      marker: { size: 11 - 2 * Math.min(index, 3), symbol: "line-ns-open", color: colourOf(index),
        line: { width: 2, color: colourOf(index) } },
      hovertemplate: `${runName(runId)}: %{y} = %{x:.3f}<extra></extra>` };
  });
  plot("chart-landmark-lines", traces, layout("Landmark positions (latest)",
    { xaxis: { title: { text: "value" } }, hovermode: "closest", linearOnly: true }));
}

function actionNames(rows) {
  const names = new Set();
  for (const row of rows) Object.keys(row.calls || {}).forEach((n) => names.add(n));
  return [...names].sort();
}

function drawCalls(rows) {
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
  const traces = [];
  overlayIds().forEach((runId, index) => {
    const runRows = state.data.get(runId)?.metrics || [];
    const prefix = index === 0 ? "" : `${runName(runId)} `;
    for (const [kind, dash] of [["exploration", "solid"], ["subaction", "dot"]]) {
      const points = binned(runRows, calls(kind));
      traces.push({ x: points.x, y: smooth(points.y), name: `${prefix}${kind}`,
        mode: "lines+markers", line: { color: index === 0 ? undefined : colourOf(index), dash } });
    }
  });
  plot("chart-calls", traces, layout(action ? `Calls of ${action}` : "Calls (no actions yet)",
    { yaxis: { title: { text: binTitle() } } }));
}

// Sums of value(row) over bins of state.bin steps, each plotted at its bin's last step.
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
  return `calls per ${state.bin.toLocaleString("en-US")} steps`;
}

function bangCalls(row) {
  return row.bang_action ? row.bang_calls : null; // null until qa(bang, 1) exists
}

function evaluationNote(row) {
  if (row.called_episodes === null || row.called_episodes === undefined) return "";
  const paired = row.paired_difference === null || row.paired_difference === undefined ? ""
    : `; own − random by episode ${row.paired_difference.toFixed(2)} ± ` +
      `${(row.paired_stderr || 0).toFixed(2)}`;
  return `qa(bang, 1) called in ${row.called_episodes} of ${row.episodes} episodes${paired}`;
}

// The babbling baseline is drawn first, thick, grey and dotted, so the agent's line over it
// never hides it; one baseline per run (each run has its own evaluation seed).
function drawRewards() {
  const baselines = [];
  const rewards = [];
  overlayIds().forEach((runId, index) => {
    const rows = state.data.get(runId)?.evaluations || [];
    const steps = rows.map((row) => row.step);
    baselines.push({
      x: steps, y: rows.map((row) => row.baseline_mean_reward),
      name: `${runName(runId)} babbling (baseline)`, mode: "lines+markers",
      line: { color: BASELINE_COLOUR, dash: "dot", width: 4 },
      marker: { symbol: "x-thin-open", size: 8, color: BASELINE_COLOUR }, opacity: 0.6,
    });
    rewards.push({
      x: steps, y: smooth(rows.map((row) => row.mean_reward)), name: runName(runId),
      mode: "lines+markers", line: { color: colourOf(index), width: 2 },
      error_y: { type: "data", array: rows.map((row) => row.stderr || 0), visible: true },
      text: rows.map(evaluationNote), hovertemplate: "%{y:.2f} %{text}",
    });
  });
  const traces = [...baselines, ...rewards];
  const run = selectedRun();
  const never = run && !run.config?.evaluate_every;
  const note = hasPoints(traces) ? {} : emptyNote(never ? "this run is not evaluated"
    : `first evaluation at step ${(run?.config?.evaluate_every || 0).toLocaleString("en-US")}`);
  plot("chart-reward", traces, layout("Evaluation reward (mean ± s.e.)",
    { yaxis: { title: { text: "reward" } }, linearOnly: true, ...note }));
}

function setUpCharts() {
  document.getElementById("calls-bin").addEventListener("change", (event) => {
    state.bin = Number(event.target.value);
    draw();
  });
  document.getElementById("calls-action").addEventListener("change", (event) => {
    state.chosenAction = event.target.value;
    draw();
  });
  const smoothing = document.getElementById("smoothing");
  const logScale = document.getElementById("log-scale");
  smoothing.value = String(state.smoothing); // as the address gave them
  document.getElementById("smoothing-value").textContent = String(state.smoothing);
  logScale.checked = state.logScale;
  smoothing.addEventListener("input", (event) => {
    state.smoothing = Number(event.target.value);
    document.getElementById("smoothing-value").textContent = event.target.value;
    writeAddress();
    draw();
  });
  logScale.addEventListener("change", (event) => {
    state.logScale = event.target.checked;
    writeAddress();
    draw();
  });
}
