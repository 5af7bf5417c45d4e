// The page of one sweep: its state and progress, the grid of its parameter points (measured
// and predicted phase), and per point the cooling curves against both theories (curves.js).
// Polls while the sweep is active; the figures are redrawn when another job has finished.
import {
  ACTIVE, MEASURED, allPages, api, badge, cancelButton, el, fmtPercent, fmtTime, gridAxes,
  groupPoints, jobLinks, link, mapLimited, paramText, poll, registry, specText, summaries,
  varyingAxes,
} from "./common.js";
import { THEORIES, pointFigures } from "./curves.js";
import { dropPlots } from "./plots.js";

const sweepId = document.body.dataset.sweepId;
const theorySelect = document.getElementById("theory");
const curves = new Map(); // job id -> its curve (a finished job's curve never changes)
let drawn = ""; // the finished jobs and the theory the figures show
let current = { sweep: null, points: [] };

function measuredText(point) {
  const s = summaries(point);
  if (!s.length) return "–";
  const counts = new Map();
  for (const x of s) counts.set(x.measured, (counts.get(x.measured) || 0) + 1);
  if (counts.size === 1) return `${MEASURED[s[0].measured]} (${s.length} of ${point.jobs.length})`;
  return [...counts].map(([m, n]) => `${MEASURED[m]} ×${n}`).join(", ");
}

function predictedText(point, theory) {
  const s = summaries(point);
  const entry = s.length ? s[0].theory[theory] : null;
  if (!entry) return "–";
  if (entry.error || entry.asymptote_error) return `n/a (${entry.error || entry.asymptote_error})`;
  const agree = s.filter((x) => x.theory[theory].agrees === true).length;
  const decided = s.filter((x) => x.theory[theory].agrees !== null).length;
  return `${entry.phase} → ${MEASURED[entry.reached]}`
    + (decided ? ` · agrees ${agree} of ${decided}` : "");
}

function renderHead(sweep) {
  document.getElementById("sweep-label").textContent = sweep.label || "";
  const c = sweep.counts;
  const other = ["running", "queued", "failed", "cancelled"].filter((k) => c[k])
    .map((k) => `${c[k]} ${k}`).join(", ");
  document.getElementById("sweep-meta").replaceChildren(
    badge(sweep.state),
    el("progress", { max: 1, value: sweep.progress ?? 0 }),
    el("span", {}, `${c.done} of ${sweep.n_jobs} jobs done (${fmtPercent(sweep.progress)})`
                   + (other ? `; ${other}` : "")),
    el("span", {}, `created ${fmtTime(sweep.created_at)} · seed ${sweep.seed}`),
    el("span", { class: "spec" }, specText(sweep.spec).join(" · ")),
    link(`/ui/phase-diagram?sweep=${sweep.id}`, "phase diagram"),
    el("a", { href: `${document.body.dataset.root}/sweeps/${sweep.id}` }, "JSON"));
  document.getElementById("sweep-actions").replaceChildren(ACTIVE.has(sweep.state)
    ? cancelButton(`/sweeps/${sweep.id}/cancel`, `sweep ${sweep.id}`, refresh) : "");
}

// what tells the points apart: the axes that vary (all of them when none does)
const pointAxes = (spec) => (varyingAxes(spec).length ? varyingAxes(spec) : gridAxes(spec));

function renderTable(sweep, points) {
  const axes = pointAxes(sweep.spec);
  const rows = points.map((p, k) => el("tr", { dataset: { point: k } },
    el("td", { "data-label": "point" }, el("a", { href: `#point-${k}` }, `${k + 1}`)),
    el("td", { "data-label": "parameters" }, paramText(p.params, axes)),
    el("td", { "data-label": "replicas" }, jobLinks(p.jobs)),
    el("td", { "data-label": "measured" }, measuredText(p)),
    ...THEORIES.map((t) => el("td", { "data-label": `predicted (${t})` }, predictedText(p, t)))));
  document.querySelector("#points tbody").replaceChildren(...rows);
}

function renderFigures(sweep, points) {
  dropPlots("point-");
  const axes = pointAxes(sweep.spec);
  const theory = theorySelect.value;
  const figures = document.getElementById("figures");
  figures.replaceChildren();
  points.forEach((p, k) => {
    const done = p.jobs.filter((j) => curves.has(j.id));
    // in the page before its plots are drawn: they take the width of their place
    const card = figures.appendChild(el("article", { class: "point", id: `point-${k}` },
      el("h3", {}, `Point ${k + 1}: ${paramText(p.params, axes)}`),
      el("p", { class: "muted" }, `measured: ${measuredText(p)} · predicted: `
        + THEORIES.map((t) => `${predictedText(p, t)} (${t})`).join("; "))));
    if (done.length) {
      pointFigures(card, done.map((j) => curves.get(j.id)),
                   { name: `point-${k}`, theory, sync: `point-${k}` });
    } else {
      card.append(el("p", { class: "note" }, "no replica has finished yet"));
    }
  });
}

// The jobs whose curve is fetched with its Boltzmann-level reference (the ``boltzmann`` block,
// a search of the store on the server): the replicas of a point share it (one collision rule,
// one tau grid) and pointFigures draws the first it finds, so one new curve of an event-driven
// point asks for it until a curve of that point has one; the others come without it
// (boltzmann=false), and a DSMC job never has one.
function askingForReference(points) {
  return new Set(points.flatMap((p) => {
    if (p.params.method === "dsmc" || p.jobs.some((j) => (curves.get(j.id) || {}).boltzmann)) {
      return [];
    }
    const next = p.jobs.find((j) => j.state === "done" && !curves.has(j.id));
    return next ? [next.id] : [];
  }));
}

async function refresh() {
  const [sweep, jobs] = await Promise.all([api(`/sweeps/${sweepId}`),
                                           allPages(`/sweeps/${sweepId}/jobs`)]);
  const points = groupPoints(jobs);
  const done = jobs.filter((j) => j.state === "done");
  const asking = askingForReference(points);
  await mapLimited(done.filter((j) => !curves.has(j.id)), 4, async (j) => curves.set(
    j.id, await api(`/jobs/${j.id}/curve${asking.has(j.id) ? "" : "?boltzmann=false"}`)));
  current = { sweep, points };
  renderHead(sweep);
  renderTable(sweep, points);
  const key = `${done.map((j) => j.id).join(",")}|${theorySelect.value}`;
  if (key !== drawn) {
    renderFigures(sweep, points);
    drawn = key;
  }
  registry.points = points.map((p) => ({ params: p.params, jobs: p.jobs.map((j) => j.id) }));
  registry.ready = true;
  return sweep;
}

theorySelect.addEventListener("change", () => {
  renderFigures(current.sweep, current.points);
  drawn = drawn.replace(/\|.*$/, `|${theorySelect.value}`);
});
poll(refresh, (sweep) => (ACTIVE.has(sweep.state) ? 2000 : null));
