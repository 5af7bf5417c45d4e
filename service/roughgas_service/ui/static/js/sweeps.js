// The sweeps: state, live progress (polled, no reload), grid and settings, created time, and a
// cancel button for the active ones.
import {
  ACTIVE, api, badge, cancelButton, el, fmtPercent, fmtTime, link, poll, registry, specText,
} from "./common.js";

const LIMIT = 100;

function parameters(spec) {
  const [grid, settings] = specText(spec);
  return [el("div", {}, grid), el("div", { class: "muted" }, settings)];
}

function row(sweep) {
  const c = sweep.counts;
  return el("tr", { dataset: { sweep: sweep.id, state: sweep.state } },
    el("td", { "data-label": "sweep" }, link(`/ui/sweeps/${sweep.id}`, `#${sweep.id}`),
       sweep.label ? el("span", { class: "label" }, ` ${sweep.label}`) : ""),
    el("td", { "data-label": "state" }, badge(sweep.state)),
    el("td", { "data-label": "progress", class: "progress" },
       el("progress", { max: 1, value: sweep.progress ?? 0 }),
       el("span", { class: "progress-text" },
          `${c.done} of ${sweep.n_jobs} jobs · ${fmtPercent(sweep.progress)}`
          + (c.failed ? ` · ${c.failed} failed` : ""))),
    el("td", { "data-label": "parameters" }, parameters(sweep.spec)),
    el("td", { "data-label": "created" }, fmtTime(sweep.created_at)),
    el("td", { class: "actions" }, ACTIVE.has(sweep.state)
      ? cancelButton(`/sweeps/${sweep.id}/cancel`, `sweep ${sweep.id}`, refresh) : ""));
}

// the API lists sweeps oldest first: the last page, newest first (the offset follows the total
// seen by the previous round)
let total = 0;

async function refresh() {
  const page = await api(`/sweeps?limit=${LIMIT}&offset=${Math.max(0, total - LIMIT)}`);
  total = page.total;
  const items = page.items.slice().reverse();
  document.querySelector("#sweeps tbody").replaceChildren(...items.map(row));
  document.getElementById("sweeps-status").textContent = total
    ? `${total} sweep${total === 1 ? "" : "s"}`
      + (total > items.length ? `, the newest ${items.length} shown` : "")
    : "No sweeps yet: create one with New sweep.";
  registry.ready = true;
  return items;
}

// quick while something runs, slow otherwise (a new sweep posted elsewhere still shows up)
poll(refresh, (items) => (items.some((s) => ACTIVE.has(s.state)) ? 1500 : 5000));
