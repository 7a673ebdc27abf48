// The run table: config columns, sort (click a heading), filter, study agents grouped under
// their study (shown on request); stop, resume and delete (delete asks first).
"use strict";

const RESUMABLE = new Set(["interrupted", "failed", "stopped"]);
const table = { sort: "id", descending: true, filter: "", studies: false };

function runLabel(run) {
  return run.name ? `#${run.id} ${run.name}` : `#${run.id}`;
}

function runFacts(run) {
  const config = run.config || {};
  return {
    id: run.id,
    status: run.status,
    step: run.step,
    seed: config.seed ?? "",
    condition: run.condition || ((config.hidden || []).length ? "hidden" : "—"),
    hidden: (config.hidden || []).join(", ") || "—",
    reveal_at: config.reveal_at ?? "",
    action_choice: (config.params || {}).action_choice || config.action_choice || "",
    name: run.name || "",
  };
}

function matches(run, filter) {
  if (!filter) return true;
  const facts = runFacts(run);
  const text = Object.values(facts).join(" ").toLowerCase() + ` #${run.id}`;
  return filter.toLowerCase().split(/\s+/).every((word) => text.includes(word));
}

function sortedRuns(runs) {
  const key = table.sort;
  const sign = table.descending ? -1 : 1;
  return [...runs].sort((a, b) => {
    const x = runFacts(a)[key];
    const y = runFacts(b)[key];
    if (x === y) return b.id - a.id;
    if (typeof x === "number" && typeof y === "number") return sign * (x - y);
    return sign * String(x).localeCompare(String(y));
  });
}

// Rows are rebuilt only when what they show changed: a row under the pointer stays the same
// element between polls (a click on it is never lost to a redraw).
function renderRuns() {
  const key = JSON.stringify([state.runs, state.selected, [...state.compare], table.filter,
    table.sort, table.descending, table.studies]);
  if (key === table.drawn) return;
  table.drawn = key;
  const body = document.querySelector("#runs tbody");
  const shown = state.runs.filter((run) => matches(run, table.filter));
  const own = sortedRuns(shown.filter((run) => run.study_id == null));
  const rows = own.map(runRow);
  const studies = new Map();
  for (const run of shown) {
    if (run.study_id == null) continue;
    if (!studies.has(run.study_id)) studies.set(run.study_id, []);
    studies.get(run.study_id).push(run);
  }
  for (const [studyId, runs] of [...studies].sort((a, b) => b[0] - a[0])) {
    const selectedInside = runs.some((run) => run.id === state.selected || state.compare.has(run.id));
    rows.push(studyRow(studyId, runs));
    if (table.studies || selectedInside) rows.push(...sortedRuns(runs).map(runRow));
  }
  body.replaceChildren(...rows);
  for (const heading of document.querySelectorAll("#runs th[data-sort]")) {
    const on = heading.dataset.sort === table.sort;
    heading.setAttribute("aria-sort", on ? (table.descending ? "descending" : "ascending") : "none");
  }
}

function studyRow(studyId, runs) {
  const row = document.createElement("tr");
  row.className = "study";
  const going = runs.filter((run) => ACTIVE.has(run.status)).length;
  const td = cell(`study ${studyId}: ${runs.length} agents` + (going ? `, ${going} going` : ""));
  td.colSpan = 10;
  row.append(td);
  row.title = "tick 'study agents' above to list them";
  return row;
}

function runRow(run) {
  const row = document.createElement("tr");
  row.className = "run" + (run.id === state.selected ? " selected" : "")
    + (run.study_id != null ? " agent" : "");
  row.dataset.runId = run.id;
  const compare = document.createElement("input");
  compare.type = "checkbox";
  compare.checked = state.compare.has(run.id);
  compare.title = "overlay this run on every chart";
  compare.setAttribute("aria-label", `compare run ${run.id}`);
  compare.addEventListener("click", (event) => {
    event.stopPropagation();
    toggleCompare(run.id, compare.checked);
  });
  const facts = runFacts(run);
  const steps = run.steps ? ` / ${run.steps.toLocaleString("en-US")}` : "";
  row.append(cell(compare), cell(runLabel(run)), cell(run.status, `status-${run.status}`),
    cell(`${run.step.toLocaleString("en-US")}${steps}`), cell(runButton(run)),
    cell(String(facts.seed)), cell(facts.condition), cell(facts.hidden),
    cell(facts.reveal_at === "" ? "—" : facts.reveal_at.toLocaleString("en-US")),
    cell(facts.action_choice));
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

// stop (going), resume (interrupted, failed or stopped: from its last checkpoint, same row) and
// delete (ended; a study's agents go with their study, so they have none)
function runButton(run) {
  const span = document.createElement("span");
  span.className = "run-buttons";
  const active = ACTIVE.has(run.status);
  if (active && run.study_id == null) span.append(actionButton(run, "stop", " danger"));
  if (!active && RESUMABLE.has(run.status) && run.study_id == null) {
    span.append(actionButton(run, "resume", ""));
  }
  if (!active && run.study_id == null) span.append(actionButton(run, "delete", " danger"));
  return span;
}

function confirmDelete(run) {
  return window.confirm(`Delete run ${runLabel(run)} (${run.step.toLocaleString("en-US")} ` +
    "steps)? Its log and checkpoints are removed for good.");
}

function actionButton(run, action, extraClass) {
  const button = document.createElement("button");
  button.className = "small" + extraClass;
  button.textContent = action;
  button.dataset.action = action;
  button.addEventListener("click", async (event) => {
    event.stopPropagation();
    if (action === "delete" && !confirmDelete(run)) return;
    button.disabled = true;
    try {
      if (action === "delete") await api(`/api/runs/${run.id}`, { method: "DELETE" });
      else await api(`/api/runs/${run.id}/${action}`, { method: "POST" });
      // deleted, or resumed (its rows after the checkpoint are logged again): fetch afresh
      if (action !== "stop") state.data.delete(run.id);
      if (action === "delete") state.compare.delete(run.id);
      if (action === "delete" && state.selected === run.id) state.selected = null;
      showMessage("", true, "runs-message");
    } catch (error) {
      showMessage(error.message, false, "runs-message");
    }
    refresh();
  });
  return button;
}

function setUpRuns() {
  document.getElementById("runs-filter").addEventListener("input", (event) => {
    table.filter = event.target.value.trim();
    renderRuns();
  });
  document.getElementById("runs-studies").addEventListener("change", (event) => {
    table.studies = event.target.checked;
    renderRuns();
  });
  for (const heading of document.querySelectorAll("#runs th[data-sort]")) {
    heading.addEventListener("click", () => {
      const key = heading.dataset.sort;
      table.descending = table.sort === key ? !table.descending : key === "id";
      table.sort = key;
      renderRuns();
    });
  }
}
