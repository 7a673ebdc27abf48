// The 3D view: viser's client, served by this app at /viser/ and reached through this page's own
// port, embedded for the selected run (/viser/ID/, or /viser/ID/STEP/ with ?step= in the
// address). Its own panel holds the timeline: each tab (each frame) has its own. The step it
// shows while paused goes into the address (read from the frame's text: same origin), so a
// reload or a link opens the view there; following live, the address has no step.
"use strict";

const view = { runId: null, step: null };

function viewAddress(runId, step) {
  return step === null ? `/viser/${runId}/` : `/viser/${runId}/${step}/`;
}

function readViewStep() {
  const step = Number(new URLSearchParams(location.search).get("step"));
  view.step = Number.isInteger(step) && step >= 0 && location.search.includes("step=") ? step
    : null;
}

// Called by the dashboard's poll with the selected run (or null): a new run reloads the frame.
function viewRefresh(run) {
  const frame = document.getElementById("view-frame");
  const id = run ? run.id : null;
  if (id === view.runId) return;
  const first = view.runId === null;
  view.runId = id;
  if (id === null) {
    frame.removeAttribute("src");
    return;
  }
  const step = first ? view.step : null; // ?step= is for the run the address opened with
  const address = viewAddress(id, step);
  frame.src = address;
  document.getElementById("view-open").href = address;
  document.getElementById("view-export").href = `/api/runs/${id}/export.viser`;
  document.getElementById("view-panel").dataset.run = String(id);
}

const VIEW_STEP_MS = 1000;

function syncViewStep() {
  const frame = document.getElementById("view-frame");
  let text = "";
  try {
    text = frame.contentDocument?.body?.innerText || "";
  } catch (error) {
    return; // not (yet) this origin's page
  }
  const found = /^step ([\d,]+)$/m.exec(text);
  if (!found || view.runId === null || view.runId !== state.selected) return;
  const query = new URLSearchParams(location.search);
  const step = found[1].replaceAll(",", "");
  if (text.includes("following live") || !text.includes("(paused)")) query.delete("step");
  else query.set("step", step);
  const search = query.toString().replaceAll("%2C", ",");
  if (search !== location.search.replace(/^\?/, "")) {
    history.replaceState(null, "", search ? `?${search}` : location.pathname);
  }
}

readViewStep();
setInterval(syncViewStep, VIEW_STEP_MS);
