// "Why no model for…?" (GET /api/runs/{id}/pairs) and the chain to qa(bang, 1)
// (GET /api/runs/{id}/ladder), both from the selected run's latest checkpoint.
"use strict";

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
