// The 3D view: viser's client, served by this app at /viser/ and reached through this page's own
// port, embedded for the selected run (/viser/ID/, or /viser/ID/STEP/ with ?step= in the
// address). Its own panel holds the timeline: each tab (each frame) has its own.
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

readViewStep();
