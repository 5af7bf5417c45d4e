// The page of one job: parameters, provenance, summary, the split of its deviation from theory
// at its Boltzmann-level (DSMC) reference, its cooling curves against both theories and the
// histograms of ln|w| (and |v|) at the requested taus.
import {
  ACTIVE, MEASURED, api, badge, cancelButton, el, fillPairs, fmt, fmtDuration, fmtInt,
  fmtPercent, fmtTime, fmtValue, jobLinks, link, poll, postButton, registry,
} from "./common.js";
import { THEORIES, pointFigures } from "./curves.js";
import { figure, legend, positive } from "./plots.js";

const jobId = document.body.dataset.jobId;
const PALETTE = ["#440154", "#3b528b", "#21918c", "#5ec962", "#c8a800", "#e35932", "#9c179e"];
const QUANTITY = { ln_w: "ln|w| (angular velocity)", v: "|v| (speed)" };
let drawn = false;

function renderMeta(job) {
  document.getElementById("job-meta").replaceChildren(
    badge(job.state),
    el("progress", { max: 1, value: job.progress.fraction ?? 0 }),
    el("span", {}, `τ ${fmt(job.progress.tau)} of ${fmt(job.params.tau_max)} · `
                   + `${fmtInt(job.progress.collisions)} collisions · `
                   + fmtPercent(job.progress.fraction)),
    ...job.sweep_ids.map((id) => link(`/ui/sweeps/${id}`, `sweep ${id}`)),
    el("a", { href: `${document.body.dataset.root}/jobs/${job.id}` }, "JSON"),
    job.state === "done"
      ? el("a", { href: `${document.body.dataset.root}/jobs/${job.id}/curve?format=csv` }, "CSV")
      : "",
    job.error ? el("span", { class: "note" }, `error: ${job.error}`) : "");
  document.getElementById("job-actions").replaceChildren(ACTIVE.has(job.state)
    ? cancelButton(`/jobs/${job.id}/cancel`, `job ${job.id}`, refresh) : "");
  fillPairs(document.getElementById("params"),
            Object.keys(job.params).sort().map((k) => [k, fmtValue(job.params[k])]));
  // the worker's record of the run (summary.run), when the job is done
  const run = (job.summary && job.summary.run) || {};
  const ran = job.finished_at && job.started_at ? job.finished_at - job.started_at : null;
  fillPairs(document.getElementById("provenance"), [
    ["kernel version", job.kernel_version], ["kernel build", run.kernel_build],
    ["seed", String(job.seed)], ["identity", el("code", {}, job.identity)],
    ["attempts", String(job.attempts)], ["priority", String(job.priority)],
    ["created", fmtTime(job.created_at)], ["started", fmtTime(job.started_at)],
    ["finished", fmtTime(job.finished_at)],
    ["run time", run.wall_s === undefined ? fmtDuration(ran)
      : `${fmtDuration(run.wall_s)} in ${run.chunks} chunks on worker ${run.worker}`],
    ["events", run.events === undefined ? undefined : fmtInt(run.events)],
    ["largest overlap", run.max_overlap === undefined ? undefined : fmt(run.max_overlap)],
  ].filter(([, v]) => v !== undefined));
}

const table = (head, rows) => el("div", { class: "table-wrap" }, el("table", { class: "list" },
  el("thead", {}, el("tr", {}, head.map((h) => el("th", {}, h)))),
  el("tbody", {}, rows.map((r) => el("tr", {}, r.map((c, i) => el("td", { "data-label": head[i] },
                                                                     c)))))));

function theoryRow(name, t) {
  const error = t.error || t.asymptote_error;
  if (error) return [name, el("span", { class: "note" }, error), "", "", "", "", ""];
  const d = t.deviation || {};
  const agrees = t.agrees === null || t.agrees === undefined ? "undecided"
    : t.agrees ? "yes" : "no";
  return [name, t.phase, MEASURED[t.reached], fmt(t.ratio), agrees,
          `${fmt(d.T_final)} / ${fmt(d.R_final)}`, `${fmt(d.T_max_abs)} / ${fmt(d.R_max_abs)}`];
}

// the summary of analysis.summarize (the run is under provenance); keys it does not know (a
// later analysis, or the error of a failed one) as pairs
function renderSummary(s) {
  const f = s.final, e = s.exponents;
  const known = new Set(["final", "counts", "exponents", "measured", "theory", "run"]);
  const pairs = el("dl", { class: "pairs" });
  fillPairs(pairs, [
    s.measured && e ? ["measured", `${MEASURED[s.measured]} (late exponents over τ `
      + `${fmt(e.window[0])} to ${fmt(e.window[1])}: T ~ τ^${fmt(e.T)}, R ~ τ^${fmt(e.R)})`]
      : null,
    f ? ["final", `τ ${fmt(f.tau)} · T ${fmt(f.T)} · R ${fmt(f.R)} · R/T ${fmt(f.R_over_T)} · `
                  + `${fmt(f.collisions_per_particle)} collisions per particle`] : null,
    s.counts ? ["collisions", Object.entries(s.counts).map(([k, v]) => `${k} ${fmtInt(v)}`)
                                .join(" · ")] : null,
    ...Object.keys(s).filter((k) => !known.has(k)).map((k) => [k, fmtValue(s[k])]),
  ].filter(Boolean));
  const theories = THEORIES.filter((n) => s.theory && s.theory[n]);
  document.getElementById("summary").replaceChildren(pairs, theories.length ? table(
    ["theory", "phase", "reaches", "ratio R/T", "agrees", "deviation at end (T / R)",
     "largest |deviation| (T / R)"], theories.map((n) => theoryRow(n, s.theory[n]))) : "");
}

// a part of the split: its relative deviation at the last sample, and the largest |.| after
const part = (d) => `${fmt(d.final)} (${fmt(d.max_abs)})`;

// The Boltzmann-level reference (the curve's ``boltzmann`` block, docs/DSMC.md): which DSMC runs
// it is, and per theory and quantity the split of the deviation from theory into closure
// (DSMC against theory) and spatial correlations (simulation against DSMC); without one, a
// button that queues it (POST /jobs/{id}/boltzmann).
function renderBoltzmann(job, block) {
  const box = document.getElementById("boltzmann");
  if (job.params.method === "dsmc") {
    box.replaceChildren(el("p", { class: "muted" }, "This is a DSMC job: the Boltzmann-level "
      + "reference of the event-driven jobs of its collision rule."));
    return;
  }
  if (!block) {
    const queued = (created) => box.replaceChildren(el("p", {},
      "Queued as ", link(`/ui/sweeps/${created.sweep.id}`, `sweep ${created.sweep.id}`),
      ": its curve and the split appear here once one of its jobs is done."));
    box.replaceChildren(el("p", { class: "muted" }, "No done DSMC job of this collision rule "
      + "yet, so the deviation from theory cannot be split into closure and spatial parts. "),
      postButton(`/jobs/${job.id}/boltzmann`, "Queue a DSMC reference",
                 `the DSMC reference of job ${job.id}`, queued));
    return;
  }
  const sp = block.split;
  const rows = THEORIES.filter((n) => sp.theory[n]).flatMap((n) => {
    const t = sp.theory[n];
    if (t.error) return [[n, "", el("span", { class: "note" }, t.error), "", "", ""]];
    return ["T", "R"].map((q) => [n, q, part(t[q].total), part(t[q].closure),
                                  part(t[q].spatial), fmt(sp.spatial[q].reference_se_final)]);
  });
  box.replaceChildren(
    el("p", {}, `The mean of ${block.replicas} DSMC run${block.replicas === 1 ? "" : "s"} (`,
       ...jobLinks(block.job_ids.map((id) => ({ id, state: "done" }))),
       `). Relative deviations from τ ${fmt(sp.tau_from)} on, at the last sample (the largest `
       + "|deviation| in brackets); total = (1 + closure) (1 + spatial) − 1."),
    table(["theory", "quantity", "total: simulation / theory − 1",
           "closure: DSMC / theory − 1", "spatial: simulation / DSMC − 1",
           "DSMC noise (relative SE at the end)"], rows));
}

// one plot per quantity: a series per tau, the probability density over the bin centres
function renderHistograms(histograms) {
  const box = document.getElementById("histograms");
  const note = document.getElementById("histograms-note");
  if (!histograms.length) {
    note.textContent = "No histograms: the sweep asked for none (histogram_taus).";
    return;
  }
  note.textContent = "Probability density at each requested τ (empty bins left out, log scale).";
  for (const quantity of Object.keys(QUANTITY)) {
    const hs = histograms.filter((h) => h.quantity === quantity);
    if (!hs.length) continue;
    const centres = (h) => h.counts.map((_, i) => (h.edges[i] + h.edges[i + 1]) / 2);
    const x = [...new Set(hs.flatMap(centres))].sort((a, b) => a - b);
    const data = hs.map((h) => {
      const total = h.counts.reduce((a, b) => a + b, 0);
      const density = (i) => h.counts[i] / (total * (h.edges[i + 1] - h.edges[i]));
      const at = new Map(centres(h).map((c, i) => [c, density(i)]));
      return positive(x.map((c) => (at.has(c) ? at.get(c) : null)));
    });
    const series = hs.map((h, i) => ({ label: `τ ${fmt(h.tau)}`, width: 2, spanGaps: true,
                                       stroke: PALETTE[i % PALETTE.length],
                                       points: { show: false } }));
    const holder = box.appendChild(el("div", {}));
    figure(holder, { name: `histogram-${quantity}`,
                     title: `${QUANTITY[quantity]} at the requested τ`,
                     x: { label: quantity === "ln_w" ? "ln|w|" : "|v|" },
                     y: { label: "probability density", log: true }, series, data: [x, ...data] });
    const excluded = hs.filter((h) => h.excluded)
      .map((h) => `τ ${fmt(h.tau)}: ${fmtInt(h.excluded)}`);
    holder.append(legend(series.map((s) => ({ label: s.label, stroke: s.stroke }))),
                  excluded.length ? el("p", { class: "muted" }, `excluded particles (w = 0 or `
                                       + `not finite): ${excluded.join(", ")}`) : "");
  }
}

async function refresh() {
  const job = await api(`/jobs/${jobId}`);
  renderMeta(job);
  if (job.state === "done" && !drawn) {
    const [curve, hist] = await Promise.all([api(`/jobs/${job.id}/curve`),
                                             api(`/jobs/${job.id}/histograms`)]);
    renderSummary(job.summary);
    renderBoltzmann(job, curve.boltzmann);
    pointFigures(document.getElementById("figures"), [curve],
                 { name: "job", theory: "consistent", sync: "job" });
    renderHistograms(hist.histograms);
    drawn = true;
  } else if (job.state !== "done") {
    document.getElementById("summary").textContent =
      `The summary is written when the job is done (now ${job.state}).`;
  }
  registry.ready = true;
  return job;
}

poll(refresh, (job) => (ACTIVE.has(job.state) ? 1500 : null));
