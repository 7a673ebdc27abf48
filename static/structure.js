// What the agent has learned, readable: the action hierarchy as a collapsible tree
// (GET /api/runs/{id}/hierarchy), a sortable, filterable DBN table (GET .../dbns) and the
// landmarks with each variable's meaning (GET .../landmarks). Fetched again when the run logs a
// newer structure; opened branches stay open.
"use strict";

const learned = {
  runId: null, step: undefined, hierarchy: null, dbns: [], landmarks: {}, open: new Set(),
  dbnSort: "brel", dbnDescending: true, dbnFilter: "", actionFilter: "", fetchedAt: 0,
};
const STRUCTURE_MS = 3000;

function fixed(value, digits = 2) {
  return value === null || value === undefined ? "–" : Number(value).toFixed(digits);
}

function percent(rate) {
  return rate === null || rate === undefined ? "–" : `${Math.round(rate * 100)} %`;
}

async function structureRefresh(run) {
  if (!run) return;
  const now = performance.now();
  const fresh = run.id === learned.runId;
  if (fresh && (now - learned.fetchedAt < STRUCTURE_MS || !ACTIVE.has(run.status))
    && learned.step !== undefined) return;
  learned.fetchedAt = now;
  const [tree, dbns, landmarks] = await Promise.all([
    api(`/api/runs/${run.id}/hierarchy`), api(`/api/runs/${run.id}/dbns`),
    api(`/api/runs/${run.id}/landmarks`)]);
  if (!fresh) learned.open.clear();
  const changed = !fresh || tree.step !== learned.step
    || JSON.stringify(landmarks.landmarks) !== JSON.stringify(learned.landmarks);
  Object.assign(learned, { runId: run.id, step: tree.step, hierarchy: tree, dbns: dbns.dbns,
    landmarks: landmarks.landmarks });
  if (changed) renderStructure();
}

function renderStructure() {
  const note = document.getElementById("structure-note");
  note.textContent = learned.step === null ? "nothing learned yet"
    : `as logged at step ${learned.step.toLocaleString("en-US")}`;
  renderTree();
  renderDbns();
  renderLandmarks();
}

// --- the action tree ---------------------------------------------------------------------------

function actionByName() {
  return new Map((learned.hierarchy?.actions || []).map((action) => [action.name, action]));
}

function renderTree() {
  const box = document.getElementById("action-tree");
  const actions = learned.hierarchy?.actions || [];
  const words = learned.actionFilter.toLowerCase().split(/\s+/).filter(Boolean);
  const shown = actions.filter((a) => words.every((w) => `${a.name} ${a.status}`.toLowerCase()
    .includes(w)));
  const order = { closed: 0, full: 1, open: 2 };
  shown.sort((a, b) => (order[a.status] ?? 3) - (order[b.status] ?? 3)
    || (b.calls?.exploration || 0) + (b.calls?.subaction || 0)
    - (a.calls?.exploration || 0) - (a.calls?.subaction || 0));
  const byName = actionByName();
  box.replaceChildren(...shown.map((action) => actionNode(action, byName, action.name, 0)));
  if (!shown.length) box.textContent = actions.length ? "no action matches" : "no actions yet";
}

function actionNode(action, byName, path, depth) {
  const details = document.createElement("details");
  details.className = `action status-${action.status}`;
  details.dataset.action = action.name;
  details.dataset.path = path;
  details.open = learned.open.has(path);
  details.addEventListener("toggle", (event) => {
    event.stopPropagation();
    if (details.open) learned.open.add(path); else learned.open.delete(path);
    if (details.open && !details.dataset.filled) fill();
  });
  const summary = document.createElement("summary");
  const calls = action.calls || {};
  const chart = document.createElement("button");
  chart.type = "button";
  chart.className = "small link";
  chart.textContent = `practised ${calls.exploration || 0}× on its own, called `
    + `${calls.subaction || 0}× by other plans`;
  chart.title = "show on the calls chart";
  chart.addEventListener("click", (event) => {
    event.preventDefault();
    state.chosenAction = action.name;
    draw();
    document.getElementById("chart-calls").scrollIntoView({ block: "center" });
  });
  const tries = action.attempts ?? 0;
  const success = tries ? `succeeds ${percent(action.rate)} of the time (${tries} tr`
    + `${tries === 1 ? "y" : "ies"})` : "not tried yet";
  const plans = action.plans.length;
  summary.append(`${action.name} `, badge(action.status),
    ` ${success} · ${plans} plan${plans === 1 ? "" : "s"} of at most 5 · ` +
    `made at step ${(action.created_at ?? 0).toLocaleString("en-US")} · `, chart);
  details.append(summary);
  const fill = () => {
    details.dataset.filled = "1";
    const list = document.createElement("ul");
    for (const plan of action.plans) list.append(planNode(plan, byName, path, depth));
    if (!action.plans.length) list.append(item("no plans yet"));
    details.append(list);
  };
  if (details.open) fill();
  return details;
}

function badge(status) {
  const span = document.createElement("span");
  span.className = `badge status-${status}`;
  span.textContent = status;
  return span;
}

function item(text) {
  const li = document.createElement("li");
  li.textContent = text;
  return li;
}

function planNode(plan, byName, path, depth) {
  const li = document.createElement("li");
  li.className = "plan";
  const dbn = plan.dbn;
  const rule = dbn ? `DBN#${dbn.id} ${dbn.antecedent} ⇒ ${dbn.consequent}` : `DBN#${plan.id}`;
  const context = plan.context?.length ? ` in context [${plan.context.join(", ")}]` : "";
  li.append(`plan ${plan.id}: ${rule}${context} · reliability (brel) ${fixed(dbn?.brel)} · ` +
    `worked ${plan.successes ?? 0} of ${plan.attempts ?? 0} times · made at step ` +
    `${(plan.created_at ?? 0).toLocaleString("en-US")}`);
  const sub = plan.subaction ? byName.get(plan.subaction) : null;
  const subPath = `${path}/${plan.id}`;
  if (sub && depth < 6 && !path.split("/").includes(sub.name)) {
    const label = document.createElement("div");
    label.className = "subaction";
    label.textContent = "subaction (first brings about the antecedent):";
    li.append(label, actionNode(sub, byName, `${subPath}/${sub.name}`, depth + 1));
  } else if (plan.subaction) {
    const leaf = document.createElement("div");
    leaf.className = "subaction";
    leaf.textContent = `subaction ${plan.subaction}` + (sub ? " (above)" : " (a motor command)");
    li.append(leaf);
  }
  return li;
}

// --- the DBN table -------------------------------------------------------------------------------

function dbnValue(dbn, key) {
  if (key === "context") return (dbn.context || []).join(", ");
  if (key === "plan") return dbn.plan ? 1 : 0;
  return dbn[key];
}

function renderDbns() {
  const words = learned.dbnFilter.toLowerCase().split(/\s+/).filter(Boolean);
  const text = (d) => `DBN#${d.id} ${d.antecedent} ${d.consequent} ${(d.context || []).join(" ")}`
    + (d.plan ? " plan" : "");
  const rows = learned.dbns.filter((d) => words.every((w) => text(d).toLowerCase().includes(w)));
  const key = learned.dbnSort;
  const sign = learned.dbnDescending ? -1 : 1;
  rows.sort((a, b) => {
    const x = dbnValue(a, key);
    const y = dbnValue(b, key);
    return typeof x === "number" && typeof y === "number" ? sign * (x - y)
      : sign * String(x).localeCompare(String(y));
  });
  const body = document.querySelector("#dbn-table tbody");
  body.replaceChildren(...rows.slice(0, 500).map((d) => {
    const row = document.createElement("tr");
    row.append(cell(String(d.id), "number"), cell(d.antecedent), cell(d.consequent),
      cell((d.context || []).join(", ") || "—"), cell(fixed(d.brel), "number"),
      cell(fixed(d.entropy), "number"), cell(d.plan ? "plan" : ""),
      cell((d.created_at ?? 0).toLocaleString("en-US"), "number"));
    return row;
  }));
  for (const heading of document.querySelectorAll("#dbn-table th[data-sort]")) {
    const on = heading.dataset.sort === key;
    heading.setAttribute("aria-sort", on ? (learned.dbnDescending ? "descending" : "ascending")
      : "none");
  }
}

// --- landmarks and the glossary --------------------------------------------------------------------

function renderLandmarks() {
  const glossary = learned.hierarchy?.glossary || {};
  const body = document.querySelector("#landmark-table tbody");
  body.replaceChildren(...Object.entries(glossary).map(([variable, meaning]) => {
    const values = learned.landmarks?.[variable] || [];
    const row = document.createElement("tr");
    row.dataset.variable = variable;
    row.append(cell(variable), cell(meaning),
      cell(values.length ? values.map((v) => fixed(v, 3)).join(", ") : "—"));
    return row;
  }));
}

function setUpStructure() {
  document.getElementById("actions-filter").addEventListener("input", (event) => {
    learned.actionFilter = event.target.value;
    renderTree();
  });
  document.getElementById("dbns-filter").addEventListener("input", (event) => {
    learned.dbnFilter = event.target.value;
    renderDbns();
  });
  for (const heading of document.querySelectorAll("#dbn-table th[data-sort]")) {
    heading.addEventListener("click", () => {
      const key = heading.dataset.sort;
      learned.dbnDescending = learned.dbnSort === key ? !learned.dbnDescending : true;
      learned.dbnSort = key;
      renderDbns();
    });
  }
}

setUpStructure();
