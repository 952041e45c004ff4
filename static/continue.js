// Issue 15, in a file of its own (others edit the report table in console.js): under a
// run's report, its continuation links and, for a faulted, aborted or interrupted run
// with defects left, "Continue: 3 of 5 defects left" (POST /api/v1/runs/{id}/continue).
"use strict";

// page: { api, say, refreshRuns, role } from console.js.
function continueOffer(report, page) {
  const wrap = document.createElement("div");
  wrap.className = "continue-offer";
  const offer = report.continuation;
  const run = report.run || {};
  if (!offer || !run.run_id) return wrap;
  const line = (text) => {
    const p = document.createElement("p");
    p.textContent = text;
    wrap.append(p);
  };
  if (report.continues) line(`Continues run ${report.continues.slice(0, 8)}.`);
  if (report.continued_by) {
    const later = (report.defects || []).filter(
      (d) => d.captured_in_run && d.captured_in_run !== run.run_id);
    line(`Continued by run ${report.continued_by.slice(0, 8)}` +
      (later.length ? `, which captured ${later.map((d) => d.label).join(", ")}.` : "."));
  }
  if (!offer.possible || page.role !== "operator") return wrap;
  const button = document.createElement("button");
  button.type = "button";
  button.className = "continue-run";
  button.textContent = `Continue: ${offer.n_left} of ${offer.n_defects} defects left`;
  button.title = "A new run from where the platform is, over the defects not captured, " +
    "in the same order";
  button.addEventListener("click", async () => {
    button.disabled = true;
    try {
      // One key per run: a second press (or a retry) answers with the same new run.
      const next = await page.api(`/api/v1/runs/${encodeURIComponent(run.run_id)}/continue`, {
        method: "POST",
        body: "{}",
        headers: {
          Accept: "application/json",
          "Content-Type": "application/json",
          "Idempotency-Key": `page-continue-${run.run_id}`,
        },
      });
      page.say(`Continuing run ${run.run_id.slice(0, 8)} as run ${next.run_id.slice(0, 8)}.`,
        false, "continue");
      await page.refreshRuns();
    } catch (error) {
      page.say(`Not continued: ${error.message}`, true, "continue");
      button.disabled = false;
    }
  });
  wrap.append(button);
  return wrap;
}

// Issue 15: a fastest order that takes longer than a second shows its progress in the
// message strip, whoever asked for it (the scene, or an MES over REST). `state`, `api`,
// `say` and `unsay` are console.js's (one global scope for the page's scripts).
const PLAN_PROGRESS_MS = 500;

async function watchPlanProgress() {
  if (state.role) {
    try {
      const { jobs } = await api("/api/v1/plans/progress");
      const slow = (jobs || []).filter((job) => job.elapsed_s >= 1);
      if (slow.length) {
        say(slow.map((job) => `Ordering ${job.n_defects} defects of '${job.mission_name}': ` +
          `${Math.floor(100 * job.fraction)} %`).join("; "), false, "plan-progress");
      } else {
        unsay("plan-progress");
      }
    } catch (_) {
      // the runs poll says what is wrong with the connection
    }
  }
  setTimeout(watchPlanProgress, PLAN_PROGRESS_MS);
}

document.addEventListener("DOMContentLoaded", () => setTimeout(watchPlanProgress, PLAN_PROGRESS_MS));
