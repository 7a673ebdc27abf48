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
    body.replaceChildren(...answer.pairs.map((pair) => pairRow(pair, answer.rules)));
    message.textContent = `${answer.pairs_found} pairs in the checkpoint at step ${answer.step}` +
      (answer.pairs_found > answer.pairs.length ? `, the ${answer.pairs.length} most probable` : "");
  } catch (error) {
    body.replaceChildren();
    message.textContent = error.message;
    message.className = "message";
  }
}

// Each rule that keeps a pair out, in words, with the numbers it compared (qlap/discovery.py).
function reasons(pair, rules) {
  const first = pair.antecedent;
  const chance = pair.base_probability;
  const words = {
    "n(E1) < min_antecedent_count": `"${first}" was seen only ${pair.n_antecedent} times; a model `
      + `needs at least ${rules.min_antecedent_count}`,
    "n(E1 ∧ soon E2) < min_pair_successes": `it was followed soon only ${pair.n_pair} times; a `
      + `model needs at least ${rules.min_pair_successes}`,
    "P(soon E2 | E1) < min_pair_lift · P(soon E2)": `not clearly more often than by chance `
      + `(${pair.probability.toFixed(3)} against ${chance.toFixed(3)}; it must be `
      + `${rules.min_pair_lift}× as often)`,
    "P(soon E2 | E1) − P(soon E2) < min_pair_gain": `too little more often than by chance `
      + `(${pair.probability.toFixed(3)} against ${chance.toFixed(3)}; it must be at least `
      + `${rules.min_pair_gain} more)`,
    "retired (a deleted DBN's pair)": "a model of it was made before and deleted as useless",
    "an event no longer exists (a landmark split its value)": "one of its events no longer "
      + "exists: a new landmark split the value it names",
    "qa(E2) is closed": "the action for the second event is already closed (reliable enough)",
  };
  return pair.blockers.map((blocker) => {
    if (blocker.startsWith("restriction 1")) {
      const best = pair.predictor;
      return `"${first}" is not one of the agent's own motor commands and it cannot yet `
        + "predict it reliably (restriction 1: " + (best ? `its best model of it, ${best.text}, `
        + `holds ${best.brel.toFixed(2)} of the time; it needs ${rules.deterministic_reliability})`
        : "no model predicts it yet)");
    }
    return words[blocker] || blocker;
  });
}

function pairRow(pair, rules) {
  const row = document.createElement("tr");
  row.append(
    cell(`${pair.antecedent} ⇒ ${pair.consequent}${pair.side ? ` (${pair.side})` : ""}`),
    cell(String(pair.n_antecedent), "number"),
    cell(String(pair.n_pair), "number"),
    cell(pair.probability.toFixed(2), "number"),
    cell(pair.base_probability.toFixed(4), "number"),
    cell(pair.blockers.includes("the DBN exists") || !pair.blockers.length ? pair.verdict
      : reasons(pair, rules).join("; ")),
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
