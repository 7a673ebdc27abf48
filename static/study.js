// The study page: both conditions overlaid, mean ± s.e. for the paper's Figs. 3-6, live.
"use strict";

const COLOURS = { "transfer": "#1f77b4", "non-transfer": "#d62728" };
const POLL_MS = 2000;
let selected = new URLSearchParams(location.search).get("id");
let timer = null;

async function getJSON(url, options) {
  const response = await fetch(url, options);
  const body = await response.json().catch(() => ({}));
  if (!response.ok) {
    const detail = typeof body.detail === "string" ? body.detail : body.message;
    throw new Error(detail || response.statusText);
  }
  return body;
}

// Transfer is drawn wide and pale under non-transfer's thin line and crosses, so two
// conditions with the same curve still both show.
function traces(figure) {
  return figure.traces.map((t) => ({
    x: t.steps, y: t.mean, name: `${t.condition}: ${t.label}`, mode: "lines+markers",
    opacity: t.condition === "transfer" ? 0.55 : 1,
    marker: t.condition === "transfer" ? { size: 10, symbol: "circle" }
      : { size: 7, symbol: "x-thin-open", line: { width: 2 } },
    line: { color: COLOURS[t.condition] || "#555", width: t.condition === "transfer" ? 5 : 2,
            dash: (t.series === "baseline" || t.series === "hand_exploration") ? "dot" : "solid" },
    error_y: { type: "data", array: t.stderr.map((e) => (e === null ? 0 : e)), visible: true },
    customdata: t.agents, hovertemplate: "%{y:.3f} (n=%{customdata})<extra>%{fullData.name}</extra>",
  }));
}

function draw(figure) {
  const layout = {
    title: { text: figure.title, font: { size: 13 }, x: 0.01, xanchor: "left", y: 0.98 },
    uirevision: figure.key,
    xaxis: { title: { text: "steps (transfer: after the variables appear)" } },
    yaxis: { title: { text: figure.y_label } }, margin: { t: 50, r: 10, b: 110, l: 55 },
    legend: { orientation: "h", y: -0.3, yanchor: "top" },
  };
  Plotly.react(figure.key, traces(figure), layout, { displaylogo: false, responsive: true,
    showSendToCloud: false, showEditInChartStudio: false });
}

// The summary tables arrive as Markdown: render their pipe tables, keep other lines as text.
function markdownTables(text) {
  const out = []; let rows = [];
  const flush = () => {
    if (!rows.length) return;
    const [head, , ...body] = rows;
    const cells = (line, tag) => line.split("|").slice(1, -1).map((c) => `<${tag}>${c.trim()}</${tag}>`).join("");
    out.push(`<table><tr>${cells(head, "th")}</tr>${body.map((r) => `<tr>${cells(r, "td")}</tr>`).join("")}</table>`);
    rows = [];
  };
  for (const line of text.split("\n")) {
    if (line.startsWith("|")) { rows.push(line); continue; }
    flush();
    if (line.trim()) out.push(`<p>${line.replace(/</g, "&lt;")}</p>`);
  }
  flush();
  return out.join("");
}

async function refreshList() {
  const studies = await getJSON("/api/studies");
  const body = document.querySelector("#studies tbody");
  body.innerHTML = "";
  for (const s of studies) {
    const row = document.createElement("tr");
    row.className = "study" + (String(s.id) === String(selected) ? " selected" : "");
    row.innerHTML = `<td>${s.id}: ${s.name}</td><td class="status-${s.status}">${s.status}</td>` +
      `<td>${s.config.agents}</td><td></td>`;
    row.onclick = () => select(s.id);
    body.appendChild(row);
  }
  if (selected === null && studies.length) select(studies[0].id);
}

async function refreshStudy() {
  if (selected === null) return;
  const [study, summary] = await Promise.all([
    getJSON(`/api/studies/${selected}`), getJSON(`/api/studies/${selected}/summary`)]);
  document.getElementById("study-title").textContent = `Study ${study.id}: ${study.name}`;
  const parts = Object.entries(study.progress).map(([c, p]) =>
    `${c}: ${p.finished}/${p.runs} agents finished, ${p.steps.toLocaleString()} agent steps`);
  document.getElementById("study-status").textContent =
    `${study.status}${study.alive ? " (running now)" : ""}. ${parts.join("; ")}`;
  document.getElementById("stop-study").hidden = !study.alive;
  document.getElementById("resume-study").hidden = study.alive || study.status === "finished";
  const csv = document.getElementById("study-csv");
  csv.hidden = false; csv.href = `/api/studies/${study.id}/agents.csv`;
  await showAgents(study.id);
  summary.figures.forEach(draw);
  document.getElementById("summary").innerHTML =
    markdownTables(summary.markdown.reward_table + "\n\n" + summary.markdown.summary_table);
  return study.alive;
}

// Each agent of the study, linked to its run on the dashboard (its charts, 3D view, structure).
async function showAgents(studyId) {
  const runs = await getJSON(`/api/runs?study_id=${studyId}`);
  const box = document.getElementById("study-agents");
  const groups = new Map();
  for (const run of [...runs].sort((a, b) => a.id - b.id)) {
    const condition = run.condition || "agents";
    if (!groups.has(condition)) groups.set(condition, []);
    groups.get(condition).push(run);
  }
  const parts = [];
  for (const [condition, members] of groups) {
    const line = document.createElement("span");
    line.className = "agents";
    line.append(`${condition}: `);
    members.forEach((run, index) => {
      const link = document.createElement("a");
      link.href = `/?run=${run.id}`;
      link.textContent = `#${run.id}`;
      link.title = `run ${run.id}: ${run.status}, step ${run.step.toLocaleString("en-US")}`;
      link.dataset.run = String(run.id);
      line.append(index ? " " : "", link);
    });
    parts.push(line);
  }
  box.replaceChildren(...parts.flatMap((part, index) => (index ? [document.createElement("br"), part]
    : [part])));
}

async function tick() {
  try {
    await refreshList();
    await refreshStudy();
  } catch (error) {
    document.getElementById("study-status").textContent = String(error.message || error);
  }
  timer = setTimeout(tick, POLL_MS);
}

function select(id) {
  selected = String(id);
  history.replaceState(null, "", `?id=${id}`);
  clearTimeout(timer);
  tick();
}

document.getElementById("study-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = new FormData(event.target);
  const body = {};
  for (const [key, value] of form.entries()) {
    if (value === "") continue;
    const text = ["name", "backend", "ray_address", "checkpoints"].includes(key);
    body[key] = text ? value : Number(value);
  }
  const message = document.getElementById("study-message");
  try {
    const study = await getJSON("/api/studies", {
      method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });
    message.className = "message ok"; message.textContent = `started study ${study.id}`;
    select(study.id);
  } catch (error) {
    message.className = "message"; message.textContent = String(error.message || error);
  }
});

document.getElementById("stop-study").onclick = () =>
  getJSON(`/api/studies/${selected}/stop`, { method: "POST" }).then(refreshStudy);
document.getElementById("resume-study").onclick = () =>
  getJSON(`/api/studies/${selected}/resume`, { method: "POST" }).then(refreshStudy);

tick();
