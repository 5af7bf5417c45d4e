// The dashboard's shared helpers: calls to the JSON API (with the token), numbers and times
// formatted for people, and a small DOM builder.  Every page's script imports this module.

export const ROOT = document.body.dataset.root || "";

// What the pages expose to the browser tests: the plots by name, the points drawn, and
// ``ready`` once a page has drawn its data.
export const registry = (window.roughgas ??= { plots: {} });
const TOKEN_KEY = "roughgas.token";

// The API token lives in sessionStorage (this tab only) and goes out as a Bearer header.
const token = {
  get: () => sessionStorage.getItem(TOKEN_KEY) || "",
  set: (value) => value ? sessionStorage.setItem(TOKEN_KEY, value)
                        : sessionStorage.removeItem(TOKEN_KEY),
};

function initTokenField() {
  const input = document.getElementById("token");
  input.value = token.get();
  input.addEventListener("input", () => token.set(input.value.trim()));
}

// An answer of the API that is not 2xx: ``detail`` is its body's detail (for 422 a list of
// {field, msg, allowed}).
class ApiError extends Error {
  constructor(status, detail, what) {
    super(`${what}: ${status} ${detailText(detail)}`);
    this.status = status;
    this.detail = detail;
  }
}

export function detailText(detail) {
  if (Array.isArray(detail)) {
    return detail.map((d) => d.msg + (d.allowed ? ` (allowed: ${d.allowed})` : "")).join("; ");
  }
  if (detail === null || detail === undefined) return "";
  return typeof detail === "string" ? detail : JSON.stringify(detail);
}

// fetch one path of the API as JSON; the token is sent with every request that changes
// something.  Throws ApiError for a non-2xx answer.
export async function api(path, { method = "GET", body } = {}) {
  const headers = { Accept: "application/json" };
  if (body !== undefined) headers["Content-Type"] = "application/json";
  if (method !== "GET" && token.get()) headers.Authorization = `Bearer ${token.get()}`;
  const response = await fetch(ROOT + path, {
    method, headers, body: body === undefined ? undefined : JSON.stringify(body),
  });
  const data = await response.json().catch(() => null);
  if (!response.ok) throw new ApiError(response.status, data && data.detail, `${method} ${path}`);
  return data;
}

// every item of a paginated listing (``items``, ``total``)
export async function allPages(path, pageSize = 500) {
  const items = [];
  const sep = path.includes("?") ? "&" : "?";
  for (;;) {
    const page = await api(`${path}${sep}limit=${pageSize}&offset=${items.length}`);
    items.push(...page.items);
    if (!page.items.length || items.length >= page.total) return items;
  }
}

// f over the items with at most ``width`` calls in flight
export async function mapLimited(items, width, f) {
  const out = new Array(items.length);
  let next = 0;
  const lane = async () => {
    while (next < items.length) {
      const i = next++;
      out[i] = await f(items[i], i);
    }
  };
  await Promise.all(Array.from({ length: Math.min(width, items.length) }, lane));
  return out;
}

export function showError(err) {
  const banner = document.getElementById("error");
  banner.textContent = err instanceof Error ? err.message : String(err);
  banner.hidden = false;
}

function clearError() {
  document.getElementById("error").hidden = true;
}

// ---------------------------------------------------------------------------- formatting
// 3 significant digits; exponent notation below 1e-3 and from 1e4 on (1.2e-5, 3.4e6);
// the API's "inf" strings as the infinity sign; null and NaN as a dash.
export function fmt(x, digits = 3) {
  if (x === "inf" || x === Infinity) return "∞";
  if (x === "-inf" || x === -Infinity) return "−∞";
  if (x === null || x === undefined || Number.isNaN(x)) return "–";
  if (typeof x !== "number") return String(x);
  if (x === 0) return "0";
  const a = Math.abs(x);
  if (a >= 1e4 || a < 1e-3) {
    const [mantissa, exponent] = x.toExponential(digits - 1).split("e");
    return `${mantissa.replace(/\.?0+$/, "")}e${exponent.replace("+", "")}`;
  }
  return String(Number(x.toPrecision(digits)));
}

export function fmtInt(n) {
  return n === null || n === undefined ? "–" : Number(n).toLocaleString("en-US");
}

export function fmtPercent(fraction) {
  return `${Math.floor(100 * (fraction ?? 0))}\u00a0%`;
}

const pad = (n) => String(n).padStart(2, "0");

// seconds since the epoch -> local "2025-01-31 14:05:09"
export function fmtTime(seconds) {
  if (seconds === null || seconds === undefined) return "–";
  const d = new Date(seconds * 1000);
  return `${d.getFullYear()}-${pad(d.getMonth() + 1)}-${pad(d.getDate())} `
    + `${pad(d.getHours())}:${pad(d.getMinutes())}:${pad(d.getSeconds())}`;
}

export function fmtDuration(seconds) {
  if (seconds === null || seconds === undefined) return "–";
  if (seconds < 60) return `${fmt(seconds)} s`;
  const m = Math.floor(seconds / 60);
  if (m < 60) return `${m} min ${Math.round(seconds - 60 * m)} s`;
  return `${Math.floor(m / 60)} h ${m % 60} min`;
}

// the measured classes of analysis.classify, in words
export const MEASURED = {
  constant_ratio: "constant R/T",
  surviving_rotation: "surviving rotation",
  undetermined: "undetermined",
  mixed: "replicas differ",
};

export const ACTIVE = new Set(["queued", "running"]);

// ---------------------------------------------------------------------------- parameters
// The grid axes of a sweep: the list-valued fields of its spec, except the taus of
// histograms and snapshots (a parameter added to the grid appears here by itself).
// The paper's order first, then any other axis by name.
const AXIS_ORDER = ["eps", "mu", "beta0", "beta_min", "cohesion"];

export function gridAxes(spec) {
  const rank = (k) => (AXIS_ORDER.includes(k) ? AXIS_ORDER.indexOf(k) : AXIS_ORDER.length);
  return Object.keys(spec).filter((k) => Array.isArray(spec[k]) && !k.endsWith("_taus"))
    .sort((a, b) => rank(a) - rank(b) || a.localeCompare(b));
}

// the grid axes with more than one value: what tells the points of a sweep apart
export const varyingAxes = (spec) => gridAxes(spec).filter((k) => spec[k].length > 1);

// jobs grouped by parameter point (all their parameters: replicas differ only in the seed),
// in the order of the jobs: [{params, jobs}]
export function groupPoints(jobs) {
  const byKey = new Map();
  for (const job of jobs) {
    const key = JSON.stringify(Object.keys(job.params).sort().map((k) => [k, job.params[k]]));
    if (!byKey.has(key)) byKey.set(key, { params: job.params, jobs: [] });
    byKey.get(key).jobs.push(job);
  }
  return [...byKey.values()];
}

// the summaries of a point's finished replicas
export const summaries = (point) => point.jobs.filter((j) => j.summary).map((j) => j.summary);

// the measured class of a point: its replicas' common one, "mixed", or null before any is done
export function measuredOf(point) {
  const classes = new Set(summaries(point).map((s) => s.measured));
  return classes.size === 0 ? null : classes.size === 1 ? [...classes][0] : "mixed";
}

// a sweep's spec in two lines: its grid, and the settings common to its jobs
const SETTINGS = ["n_particles", "volume_fraction", "tau_max", "samples", "replicas"];

export function specText(spec) {
  return [paramText(spec, gridAxes(spec)), paramText(spec, SETTINGS)];
}

export function paramText(params, keys) {
  return keys.filter((k) => k in params).map((k) => `${k} ${fmtValue(params[k])}`).join(" · ");
}

// a parameter or summary value: lists joined, objects as "key value" pairs, integers below
// 1e5 in full
export function fmtValue(v) {
  if (Array.isArray(v)) return v.length ? v.map(fmtValue).join(", ") : "none";
  if (v !== null && typeof v === "object") {
    return Object.entries(v).map(([k, x]) => `${k} ${fmtValue(x)}`).join(" · ");
  }
  if (typeof v === "number" && Number.isInteger(v) && Math.abs(v) < 1e5) return String(v);
  return fmt(v);
}

// ---------------------------------------------------------------------------- DOM
// el("a", {href, class, dataset: {...}, onclick}, child, ...): null/false children and
// attributes are left out.
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === null || v === undefined || v === false) continue;
    if (k === "class") node.className = v;
    else if (k === "dataset") Object.assign(node.dataset, v);
    else if (k.startsWith("on")) node.addEventListener(k.slice(2), v);
    else node.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children.flat()) {
    if (c !== null && c !== undefined && c !== false) node.append(c);
  }
  return node;
}

export function link(path, text) {
  return el("a", { href: ROOT + path }, text);
}

// links to jobs' pages, coloured by their state
export function jobLinks(jobs) {
  return jobs.flatMap((j, i) => [i ? " " : "", el("a", {
    href: `${ROOT}/ui/jobs/${j.id}`, class: `job ${j.state}`, title: `job ${j.id}: ${j.state}`,
  }, `#${j.id}`)]);
}

export function badge(state) {
  return el("span", { class: `badge ${state}` }, state);
}

// a <dl> filled with [term, value] pairs
export function fillPairs(dl, pairs) {
  dl.replaceChildren(...pairs.flatMap(([k, v]) => [el("dt", {}, k), el("dd", {}, v)]));
}

// a button that POSTs to ``path`` (with the API token) and hands the response to ``done``:
// after ``ask`` is confirmed when given; a 401 says that the token is missing
export function postButton(path, label, what, done, { ask = null, cls = "" } = {}) {
  return el("button", {
    class: cls, type: "button",
    onclick: async (event) => {
      if (ask && !window.confirm(ask)) return;
      event.target.disabled = true;
      try {
        done(await api(path, { method: "POST" }));
      } catch (err) {
        event.target.disabled = false;
        showError(err.status === 401
          ? `${what}: the server needs an API token; enter it in the token field at the top`
          : err);
      }
    },
  }, label);
}

// the cancel button of a sweep or a job; ``done`` receives the updated record
export function cancelButton(path, what, done) {
  return postButton(path, "Cancel", what, done, { ask: `Cancel ${what}?`, cls: "danger" });
}

// poll(f, interval(result)): run f, then again after the interval it returns (null: stop);
// a tab in the background is not polled.  A failed round shows its error (cleared by the next
// round that succeeds) and is retried after 5 s.
export function poll(f, interval) {
  let failed = false;
  const step = async () => {
    let wait = null;
    try {
      wait = interval(await f());
      if (failed) clearError();
      failed = false;
    } catch (err) {
      showError(err);
      failed = true;
      wait = 5000;
    }
    if (wait !== null) setTimeout(() => (document.hidden ? step.later() : step()), wait);
  };
  step.later = () => document.addEventListener("visibilitychange", step, { once: true });
  return step();
}

initTokenField();
