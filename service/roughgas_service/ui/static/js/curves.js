// The cooling curves of one parameter point: T(tau), R(tau) and R/T(tau) log-log (the replica
// mean with a band of +-1 standard error, both theories, the Boltzmann-level DSMC curve when
// the curve carries one) and the residual against the chosen theory.  Used by the sweep page
// (one point, its replicas) and the job page (one replica).
import { el } from "./common.js";
import { HIDDEN as hidden, STYLE, figure, legend, positive } from "./plots.js";

export const THEORIES = ["paper", "consistent"];

const X = { label: "τ = ν √T(0) t", log: true };
const RESIDUAL = { T: { stroke: "#222222", band: "rgba(34, 34, 34, 0.14)" },
                   R: { stroke: "#1b9e77", band: "rgba(27, 158, 119, 0.18)" } };
const QUANTITIES = [
  { key: "T", title: "translational energy T(τ)", label: "T = T_tr / T_tr(0)" },
  { key: "R", title: "rotational energy R(τ)", label: "R = T_rot / T_tr(0)" },
  { key: "RT", title: "ratio R/T", label: "R / T" },
];

// mean and mean +- 1 standard error over replicas, sample by sample; nulls are skipped
function replicaStats(rows) {
  const mean = [], lo = [], hi = [];
  for (let i = 0; i < rows[0].length; i++) {
    const v = rows.map((r) => r[i]).filter(Number.isFinite);
    const m = v.length ? v.reduce((a, b) => a + b, 0) / v.length : null;
    const se = v.length > 1
      ? Math.sqrt(v.reduce((a, b) => a + (b - m) ** 2, 0) / (v.length - 1) / v.length) : null;
    mean.push(m);
    lo.push(se === null ? null : m - se);
    hi.push(se === null ? null : m + se);
  }
  return { mean, lo, hi, n: rows.length };
}

const ratio = (a, b) => a.map((x, i) => (Number.isFinite(x) && b[i] > 0 ? x / b[i] : null));

// the DSMC block (tau, T, R) on the simulation's grid: as it is when the grids agree, else
// interpolated linearly in log-log, null outside its range
function onGrid(tau, block, key) {
  const bt = block.tau, by = block[key];
  if (bt.length === tau.length && bt.every((t, i) => Math.abs(t - tau[i]) <= 1e-9 * tau[i])) {
    return by.slice();
  }
  return tau.map((t) => {
    const j = bt.findIndex((x) => x >= t);
    if (j < 0 || (j === 0 && bt[0] !== t)) return null;
    if (bt[j] === t) return by[j];
    const [a, b] = [by[j - 1], by[j]];
    if (!(a > 0 && b > 0)) return null;
    const f = Math.log(t / bt[j - 1]) / Math.log(bt[j] / bt[j - 1]);
    return Math.exp(Math.log(a) + f * (Math.log(b) - Math.log(a)));
  });
}

// series and data of one log-log plot: band edges, the mean, the theories, the DSMC curve
function curveSeries(stats, theories, boltzmann) {
  const series = [], data = [], bands = [];
  if (stats.n > 1) {
    series.push({ ...hidden, label: "mean − s.e." }, { ...hidden, label: "mean + s.e." });
    data.push(positive(stats.lo), positive(stats.hi));
    bands.push({ series: [2, 1], fill: STYLE.band });
  }
  series.push({ ...STYLE.simulation, points: { show: false },
                label: stats.n > 1 ? `simulation (mean of ${stats.n})` : "simulation" });
  data.push(positive(stats.mean));
  for (const [name, values] of Object.entries(theories)) {
    series.push({ ...STYLE[name], label: name, points: { show: false } });
    data.push(positive(values));
  }
  if (boltzmann) {
    series.push({ ...STYLE.boltzmann, label: "Boltzmann (DSMC)", points: { show: false } });
    data.push(positive(boltzmann));
  }
  return { series, data, bands };
}

// simulation / theory - 1 for T and R with their bands, where keep[i]
function residualSeries(stats, theory, keep) {
  const series = [], data = [], bands = [];
  for (const key of ["T", "R"]) {
    const s = stats[key], ref = theory[key];
    const rel = (a) => a.map((v, i) => (keep[i] && v !== null && ref[i] > 0 ? v / ref[i] - 1
                                                                            : null));
    if (s.n > 1) {
      series.push({ ...hidden, label: `${key} − s.e.` }, { ...hidden, label: `${key} + s.e.` });
      data.push(rel(s.lo), rel(s.hi));
      bands.push({ series: [series.length, series.length - 1], fill: RESIDUAL[key].band });
    }
    series.push({ stroke: RESIDUAL[key].stroke, width: 2, label: key, points: { show: false } });
    data.push(rel(s.mean));
  }
  return { series, data, bands };
}

// a horizontal line at y = 0 (the residual's reference)
function zeroLine(u) {
  const y = Math.round(u.valToPos(0, "y", true));
  if (y < u.bbox.top || y > u.bbox.top + u.bbox.height) return;
  const ctx = u.ctx;
  ctx.save();
  ctx.strokeStyle = "#888";
  ctx.lineWidth = 1;
  ctx.beginPath();
  ctx.moveTo(u.bbox.left, y);
  ctx.lineTo(u.bbox.left + u.bbox.width, y);
  ctx.stroke();
  ctx.restore();
}

function legendEntries(n, theories, boltzmann) {
  return [
    { label: n > 1 ? `simulation, mean of ${n} replicas` : "simulation", ...STYLE.simulation },
    n > 1 ? { label: "±1 standard error", fill: STYLE.band } : null,
    ...theories.map((name) => ({ label: `theory: ${name}`, ...STYLE[name] })),
    boltzmann ? { label: "Boltzmann level (DSMC)", ...STYLE.boltzmann } : null,
    { label: "residual of T", stroke: RESIDUAL.T.stroke },
    { label: "residual of R", stroke: RESIDUAL.R.stroke },
  ].filter(Boolean);
}

// a curve with its samples at tau > 0 only (the first sample, tau = 0, has no place on a log
// axis); the DSMC block keeps its own grid
function logSamples(c) {
  const at = c.tau.flatMap((t, i) => (t > 0 ? [i] : []));
  const pick = (a) => at.map((i) => a[i]);
  const pickAll = (o) => Object.fromEntries(Object.entries(o).map(([k, v]) => [
    k, Array.isArray(v) ? pick(v) : v]));
  return { ...c, tau: pick(c.tau), simulation: pickAll(c.simulation),
           theory: Object.fromEntries(Object.entries(c.theory).map(([k, v]) => [k, pickAll(v)])) };
}

// The four figures of one point into ``container`` from the curves of its replicas (the JSON
// of GET /jobs/{id}/curve, one tau grid); plots are named `${name}-T`, -R, -RT, -residual.
export function pointFigures(container, all, { name, theory, sync }) {
  const curves = all.filter((c) => c.tau.length === all[0].tau.length).map(logSamples);
  const tau = curves[0].tau;
  const stats = {
    T: replicaStats(curves.map((c) => c.simulation.T)),
    R: replicaStats(curves.map((c) => c.simulation.R)),
    RT: replicaStats(curves.map((c) => ratio(c.simulation.R, c.simulation.T))),
  };
  const th = curves[0].theory;
  const usable = THEORIES.filter((n) => th[n] && th[n].T);
  const theoryOf = (key) => Object.fromEntries(usable.map((n) => [
    n, key === "RT" ? ratio(th[n].R, th[n].T) : th[n][key]]));
  const block = (curves.find((c) => c.boltzmann) || {}).boltzmann;
  const dsmc = block && { T: onGrid(tau, block, "T"), R: onGrid(tau, block, "R") };
  if (dsmc) dsmc.RT = ratio(dsmc.R, dsmc.T);

  const grid = el("div", { class: "figure-grid" });
  container.append(grid);
  for (const q of QUANTITIES) {
    const { series, data, bands } = curveSeries(stats[q.key], theoryOf(q.key),
                                                dsmc && dsmc[q.key]);
    figure(grid, { name: `${name}-${q.key}`, title: q.title, x: X,
                   y: { label: q.label, log: true }, series, data: [tau, ...data], bands, sync });
  }
  // before one collision per particle the relative deviation is shot noise: left out
  const cpp = replicaStats(curves.map((c) => c.simulation.collisions_per_particle)).mean;
  const keep = cpp.map((c) => c !== null && c >= 1);
  if (usable.includes(theory)) {
    const { series, data, bands } = residualSeries(stats, th[theory], keep);
    figure(grid, { name: `${name}-residual`,
                   title: `residual against ${theory}: simulation / theory − 1`,
                   x: X, y: { label: "relative deviation" }, series, data: [tau, ...data],
                   bands, sync, draw: zeroLine });
  } else {
    grid.append(el("p", { class: "note" }, `no residual: ${theory} theory: `
                                           + ((th[theory] || {}).error || "not in the curve")));
  }
  container.append(legend(legendEntries(curves.length, usable, dsmc)));
  for (const n of THEORIES.filter((x) => !usable.includes(x))) {
    container.append(el("p", { class: "note" }, `${n} theory not drawn: ${(th[n] || {}).error}`));
  }
}
