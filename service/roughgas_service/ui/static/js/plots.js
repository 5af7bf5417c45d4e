// The dashboard's figures on uPlot (vendored, the global ``uPlot``): axes with ticks formatted
// for people, a readout of the values under the cursor, an HTML legend with the lines' real
// colours and dashes, and resizing with the page.  Every plot is registered as
// window.roughgas.plots[name]: the browser tests count its series and points there.
import { el, fmt, registry } from "./common.js";

// distinct colours and dash styles (the dashes survive printing in black and white)
export const STYLE = {
  simulation: { stroke: "#222222", width: 2 },
  band: "rgba(34, 34, 34, 0.16)",
  paper: { stroke: "#d95f02", width: 2, dash: [10, 5] },
  consistent: { stroke: "#1f78b4", width: 2, dash: [6, 3, 1.5, 3] },
  boltzmann: { stroke: "#7b3294", width: 2.5, dash: [1.5, 3] },
};

// an object without its undefined entries (uPlot would take them over its defaults)
const defined = (o) => Object.fromEntries(Object.entries(o).filter(([, v]) => v !== undefined));

const ticks = (u, splits) => splits.map((v) => (v === null || v === undefined ? null : fmt(v)));

const axis = (label, size) => defined({
  label, size, values: ticks, stroke: "#333",
  font: "12px system-ui, sans-serif", labelFont: "13px system-ui, sans-serif",
  grid: { stroke: "#e6e6e6", width: 1 }, ticks: { stroke: "#cccccc", width: 1 },
});

const scale = (a) => defined({ distr: a.log ? 3 : 1, log: a.log ? 10 : undefined,
                               range: a.range, time: false });

// an invisible series: the edge of a band
export const HIDDEN = { stroke: "rgba(0, 0, 0, 0)", width: 0, readout: false,
                        points: { show: false } };

const plotHeight = () => (window.innerWidth < 600 ? 210 : 250);

// values for a log axis: positive and finite, or null (a gap)
export const positive = (values) => values.map((v) => (Number.isFinite(v) && v > 0 ? v : null));

function showReadout(u, node, xLabel) {
  const i = u.cursor.idx;
  if (i === null || i === undefined) {
    node.textContent = "\u00a0";
    return;
  }
  const parts = [`${xLabel} ${fmt(u.data[0][i])}`];
  u.series.forEach((s, k) => {
    if (k && s.readout !== false && u.data[k][i] !== null && u.data[k][i] !== undefined) {
      parts.push(`${s.label} ${fmt(u.data[k][i])}`);
    }
  });
  node.textContent = parts.join(" · ");
}

// A figure appended to ``container``: spec = {name, title, x: {label, log, range},
// y: {label, log, range}, series: uPlot series options (plus readout: false to keep a band's
// edge out of the readout), data: uPlot's aligned data, bands, draw (a hook), sync (a key
// that links the cursors of a group of plots), height (default plotHeight())}.  Drag along x
// to zoom, double-click to reset.
export function figure(container, spec) {
  const holder = el("div", { class: "plot", dataset: { plot: spec.name } });
  const readout = el("div", { class: "readout" }, "\u00a0");
  container.append(el("figure", { class: "figure" }, el("figcaption", {}, spec.title),
                      holder, readout));
  const height = spec.height ?? plotHeight();
  const cursor = { drag: { x: true, y: false } };
  if (spec.sync) cursor.sync = { key: spec.sync };
  const u = new uPlot({
    width: Math.max(200, holder.clientWidth), height, cursor,
    legend: { show: false },
    scales: { x: scale(spec.x), y: scale(spec.y) },
    axes: [axis(spec.x.label), axis(spec.y.label, 62)],
    series: [{ label: spec.x.label }, ...spec.series],
    bands: spec.bands ?? [],
    hooks: { setCursor: [(p) => showReadout(p, readout, spec.x.label)],
             draw: spec.draw ? [spec.draw] : [] },
  }, spec.data, holder);
  registry.plots[spec.name] = u;
  const resize = new ResizeObserver(() => {
    const width = holder.clientWidth;
    if (width && width !== u.width) u.setSize({ width, height });
  });
  resize.observe(holder);
  u.hooks.destroy = [() => resize.disconnect()];
  return u;
}

// destroy the registered plots whose names start with ``prefix`` (before a redraw)
export function dropPlots(prefix) {
  for (const [name, u] of Object.entries(registry.plots)) {
    if (name.startsWith(prefix)) {
      u.destroy();
      delete registry.plots[name];
    }
  }
}

const SVG = "http://www.w3.org/2000/svg";

function swatch({ stroke, width = 2, dash, fill, marker }) {
  const svg = document.createElementNS(SVG, "svg");
  svg.setAttribute("width", "30");
  svg.setAttribute("height", "12");
  svg.setAttribute("aria-hidden", "true");
  const kind = marker ? "circle" : fill && !stroke ? "rect" : "line";
  const shape = document.createElementNS(SVG, kind);
  const attrs = marker ? { cx: 15, cy: 6, r: 5, fill: marker, stroke: "#fff" }
    : fill && !stroke ? { x: 1, y: 1, width: 28, height: 10, fill }
    : { x1: 1, y1: 6, x2: 29, y2: 6, stroke, "stroke-width": width,
        "stroke-dasharray": dash ? dash.join(" ") : "none" };
  for (const [k, v] of Object.entries(attrs)) shape.setAttribute(k, v);
  svg.append(shape);
  return svg;
}

// an HTML legend: entries [{label, stroke, width, dash} | {label, fill} | {label, marker}]
export function legend(entries) {
  return el("div", { class: "legend" },
            entries.map((e) => el("span", { class: "key" }, swatch(e), e.label)));
}
