// The phase diagram: mu1(eps) and mu2(eps) of the chosen theory at one beta0 and q
// (GET /theory/phase-diagram), the three phases shaded between them, and a sweep's simulated
// points coloured by their measured phase.  Query: ?sweep=ID (its beta0 and q), ?beta0=, ?q=,
// ?theory=paper|consistent.
import {
  MEASURED, allPages, api, el, fmt, groupPoints, jobLinks, mapLimited, measuredOf, showError,
  registry, summaries,
} from "./common.js";
import { HIDDEN, dropPlots, figure, legend } from "./plots.js";

const input = Object.fromEntries(["sweep", "beta0", "q", "theory"].map((k) => [
  k, document.getElementById(k)]));
const PHASES = {
  smooth: { fill: "rgba(31, 120, 180, 0.14)", text: "#1f5fa8" },
  intermediate: { fill: "rgba(255, 190, 0, 0.22)", text: "#8a6400" },
  rough: { fill: "rgba(215, 48, 39, 0.14)", text: "#a8281f" },
};
const MARKER = { constant_ratio: "#c0392b", surviving_rotation: "#1f5fa8",
                 undetermined: "#7f7f7f", mixed: "#111111" };
const GRID = "eps_min=0.01&eps_max=0.99&eps_points=99";
// series of the plot: 1 zero (lower edge of "smooth"), 2 mu1, 3 mu2, 4 the top, then points
const MU1 = 2, MU2 = 3;

// the phase a point of the diagram lies in
const regionOf = (mu, mu1, mu2) => (mu < mu1 ? "smooth" : mu < mu2 ? "intermediate" : "rough");
const muValue = (mu) => (mu === "inf" ? Infinity : mu);

async function sweepOptions(selected) {
  const { total } = await api("/sweeps?limit=1");
  const page = await api(`/sweeps?limit=100&offset=${Math.max(0, total - 100)}`);
  const ids = page.items.map((s) => s.id);
  const options = page.items.slice().reverse().map((s) => el("option", { value: s.id },
    `#${s.id}${s.label ? ` ${s.label}` : ""} (${s.state})`));
  if (selected && !ids.includes(Number(selected))) {
    options.unshift(el("option", { value: selected }, `#${selected}`));
  }
  input.sweep.append(...options);
  input.sweep.value = selected || "";
}

// the sweep's finished jobs at the drawn beta0 and q, as points; the inputs follow the sweep
async function sweepPoints(sweepId, beta0Asked) {
  const sweep = await api(`/sweeps/${sweepId}`);
  const betas = sweep.spec.beta0;
  const asked = beta0Asked === null ? NaN : Number(beta0Asked);
  input.beta0.value = String(betas.includes(asked) ? asked : betas[0]);
  input.q.value = String(sweep.spec.q);
  const beta0 = Number(input.beta0.value), q = Number(input.q.value);
  const jobs = (await allPages(`/sweeps/${sweepId}/jobs?state=done`))
    .filter((j) => j.params.beta0 === beta0 && j.params.q === q);
  return { sweep, points: groupPoints(jobs), betas };
}

// the simulated points in canvas pixels (series 5 on)
function markerPixels(u) {
  return u.data.slice(5).flatMap((ys) => ys.flatMap((y, i) => (y === null ? [] : [
    [u.valToPos(u.data[0][i], "x", true), u.valToPos(y, "y", true)]])));
}

// the name of each phase where its region is tallest and no simulated point is in the way
function regionLabels(u) {
  const [x, lower, mu1, mu2, top] = u.data;
  const ctx = u.ctx;
  const px = devicePixelRatio;
  const markers = markerPixels(u);
  ctx.save();
  ctx.font = `${Math.round(13 * px)}px system-ui, sans-serif`;
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  for (const [name, lo, hi] of [["smooth", lower, mu1], ["intermediate", mu1, mu2],
                                ["rough", mu2, top]]) {
    const half = ctx.measureText(name).width / 2 + 8 * px;
    const spots = x.map((e, i) => ({ i, height: hi[i] - lo[i] }))
      .filter(({ i }) => x[i] > 0.08 && x[i] < 0.92 && hi[i] !== null && lo[i] !== null)
      .sort((a, b) => b.height - a.height)
      .map(({ i }) => ({ i, cx: u.valToPos(x[i], "x", true),
                         cy: u.valToPos((lo[i] + hi[i]) / 2, "y", true),
                         room: u.valToPos(lo[i], "y", true) - u.valToPos(hi[i], "y", true) }))
      .filter((s) => s.room >= 18 * px && markers.every(([mx, my]) =>
        Math.abs(mx - s.cx) > half || Math.abs(my - s.cy) > 14 * px));
    if (!spots.length) continue;
    ctx.fillStyle = PHASES[name].text;
    ctx.fillText(name, spots[0].cx, spots[0].cy);
  }
  ctx.restore();
}

// "∞" on the mu axis at the top edge, where the points with mu = inf are drawn
function infinityTick(u) {
  const ctx = u.ctx;
  ctx.save();
  ctx.font = `${Math.round(14 * devicePixelRatio)}px system-ui, sans-serif`;
  ctx.fillStyle = "#333";
  ctx.textAlign = "right";
  ctx.textBaseline = "middle";
  ctx.fillText("∞", u.bbox.left - 8 * devicePixelRatio, u.bbox.top);
  ctx.restore();
}

function renderTable(drawnPoints, theory) {
  document.querySelector("#phase-points tbody").replaceChildren(...drawnPoints.map((p) => {
    const predicted = summaries(p)[0].theory[theory] || {};
    return el("tr", { dataset: { region: p.region } },
      el("td", { "data-label": "eps" }, fmt(p.params.eps)),
      el("td", { "data-label": "mu" }, fmt(p.params.mu)),
      el("td", { "data-label": "measured" }, el("span", { class: "dot",
        style: `background:${MARKER[p.measured]}` }), ` ${MEASURED[p.measured]}`),
      el("td", { "data-label": "predicted" }, predicted.phase
        ? `${predicted.phase} (drawn in ${p.region})` : predicted.error || "–"),
      el("td", { "data-label": "jobs" }, jobLinks(p.jobs)));
  }));
}

async function draw() {
  const url = new URLSearchParams(location.search);
  const theory = input.theory.value;
  const found = input.sweep.value ? await sweepPoints(input.sweep.value, url.get("beta0"))
    : { points: [] };
  const beta0 = input.beta0.value.trim(), q = input.q.value.trim();
  const query = `beta0=${encodeURIComponent(beta0)}&q=${encodeURIComponent(q)}&theory=${theory}`;
  const diagram = await api(`/theory/phase-diagram?${query}&${GRID}`);
  // exact critical values at every simulated eps, merged into the diagram's grid
  const extra = [...new Set(found.points.map((p) => p.params.eps))]
    .filter((e) => !diagram.eps.includes(e));
  const critical = await mapLimited(extra, 4, (e) => api(`/theory/critical?${query}&eps=${e}`));
  const rows = diagram.eps.map((e, i) => [e, diagram.mu1[i], diagram.mu2[i]])
    .concat(critical.map((c) => [c.eps, c.mu1, c.mu2])).sort((a, b) => a[0] - b[0]);
  const x = rows.map((r) => r[0]);
  const finiteMu = found.points.map((p) => muValue(p.params.mu)).filter(Number.isFinite);
  const top = Math.max(0.1, 1.05 * Math.max(...rows.map((r) => r[2] ?? 0)),
                       1.1 * Math.max(0, ...finiteMu));
  const drawnPoints = found.points.map((p) => {
    const i = x.indexOf(p.params.eps);
    const mu = Math.min(muValue(p.params.mu), top);
    return { ...p, index: i, mu, measured: measuredOf(p),
             region: regionOf(mu, rows[i][1], rows[i][2]) };
  });
  const pointSeries = drawnPoints.map((p) => ({
    label: `ε ${fmt(p.params.eps)}, μ ${fmt(p.params.mu)}`, stroke: MARKER[p.measured],
    paths: () => null, points: { show: true, size: 12, width: 2, stroke: "#ffffff",
                                 fill: MARKER[p.measured] } }));
  const box = document.getElementById("phase-plot");
  dropPlots("phase");
  box.replaceChildren();
  figure(box, {
    name: "phase", title: `${theory} theory, β0 = ${fmt(Number(beta0))}, q = ${fmt(Number(q))}`,
    height: Math.round(Math.min(560, Math.max(320, 0.42 * window.innerWidth))),
    x: { label: "ε (normal restitution)" },
    y: { label: "μ (Coulomb friction)", range: [0, top] },
    series: [{ ...HIDDEN, label: "0" },
             { label: "μ1", stroke: "#333333", width: 2, points: { show: false } },
             { label: "μ2", stroke: "#333333", width: 2, dash: [8, 4], points: { show: false } },
             { ...HIDDEN, label: "top" }, ...pointSeries],
    data: [x, x.map(() => 0), rows.map((r) => r[1]), rows.map((r) => r[2]), x.map(() => top),
           ...drawnPoints.map((p) => x.map((_, i) => (i === p.index ? p.mu : null)))],
    bands: [{ series: [MU1, 1], fill: PHASES.smooth.fill },
            { series: [MU2, MU1], fill: PHASES.intermediate.fill },
            { series: [4, MU2], fill: PHASES.rough.fill }],
    draw: (u) => {
      regionLabels(u);
      if (drawnPoints.some((p) => p.params.mu === "inf")) infinityTick(u);
    },
  });
  const measuredShown = [...new Set(drawnPoints.map((p) => p.measured))];
  document.getElementById("phase-legend").replaceChildren(legend([
    { label: "μ1(ε)", stroke: "#333333" }, { label: "μ2(ε)", stroke: "#333333", dash: [8, 4] },
    ...Object.entries(PHASES).map(([name, s]) => ({ label: `${name} phase`, fill: s.fill })),
    ...measuredShown.map((m) => ({ label: `measured: ${MEASURED[m]}`, marker: MARKER[m] }))]));
  document.getElementById("phase-caption").textContent = found.sweep
    ? `Sweep ${found.sweep.id}: ${drawnPoints.length} finished point(s) at `
      + `β0 = ${fmt(Number(beta0))}`
      + (found.betas.length > 1 ? ` (its β0 values: ${found.betas.map(fmt).join(", ")})` : "")
      + (drawnPoints.some((p) => p.params.mu === "inf") ? "; μ = ∞ is drawn at the top edge"
        : "")
    : "Choose a sweep to add its simulated points.";
  renderTable(drawnPoints, theory);
  registry.phasePoints = drawnPoints.map((p, k) => ({
    series: 5 + k, eps: p.params.eps, mu: p.params.mu, measured: p.measured, region: p.region,
    jobs: p.jobs.map((j) => j.id) }));
  registry.markers = MARKER;
  registry.ready = true;
}

async function start() {
  const url = new URLSearchParams(location.search);
  for (const k of ["beta0", "q", "theory"]) if (url.get(k)) input[k].value = url.get(k);
  await sweepOptions(url.get("sweep"));
  await draw();
}

input.sweep.form.addEventListener("submit", (event) => {
  event.preventDefault();
  const url = new URLSearchParams();
  for (const k of ["sweep", "beta0", "q", "theory"]) if (input[k].value) url.set(k, input[k].value);
  if (input.sweep.value) url.delete("q");
  history.replaceState(null, "", `?${url}`);
  draw().catch(showError);
});
input.sweep.addEventListener("change", () => input.sweep.form.requestSubmit());
input.theory.addEventListener("change", () => input.sweep.form.requestSubmit());
start().catch(showError);
