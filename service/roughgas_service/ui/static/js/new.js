// The new-sweep form (its fields rendered from the API's schema of POST /sweeps): sends what
// was typed, numbers as numbers and anything else as it is, so that the API judges every value;
// its 422 messages appear beside the fields they name, the rest above the form.
import { ROOT, api, detailText, registry } from "./common.js";

const form = document.getElementById("new-sweep");
const formError = document.getElementById("form-error");
const status = document.getElementById("form-status");

// "1e4" -> 10000, "inf" -> "inf": a token that is not a finite number goes as a string
const typed = (text) => (text !== "" && Number.isFinite(Number(text)) ? Number(text) : text);

// the request body: a field left empty is left out (the API's default), except a list,
// which is sent empty (the API says whether it may be)
function body() {
  const out = {};
  for (const field of form.querySelectorAll(".field")) {
    const name = field.dataset.field, kind = field.dataset.kind;
    const control = field.querySelector("input, select");
    if (kind === "boolean") out[name] = control.checked;
    else if (kind === "choice") out[name] = control.value;
    else if (kind === "list") out[name] = control.value.split(/[\s,;]+/).filter(Boolean).map(typed);
    else if (control.value.trim() !== "") {
      out[name] = kind === "text" ? control.value : typed(control.value.trim());
    }
  }
  return out;
}

function clearProblems() {
  formError.hidden = true;
  for (const field of form.querySelectorAll(".field")) {
    field.classList.remove("invalid");
    field.querySelector(".field-error").hidden = true;
    field.querySelector("input, select").removeAttribute("aria-invalid");
  }
}

// each problem beside its field; problems naming no field of the form above it
function showProblems(detail) {
  const elsewhere = [];
  for (const problem of Array.isArray(detail) ? detail : [{ msg: detailText(detail) }]) {
    const field = problem.field && form.querySelector(`.field[data-field="${problem.field}"]`);
    if (!field) {
      elsewhere.push(problem);
      continue;
    }
    const box = field.querySelector(".field-error");
    box.textContent = problem.msg + (problem.allowed ? ` (allowed: ${problem.allowed})` : "");
    box.hidden = false;
    field.classList.add("invalid");
    field.querySelector("input, select").setAttribute("aria-invalid", "true");
  }
  if (elsewhere.length) {
    formError.textContent = detailText(elsewhere);
    formError.hidden = false;
  }
  const first = form.querySelector(".field.invalid input, .field.invalid select");
  (first || formError).scrollIntoView({ block: "center" });
}

form.addEventListener("submit", async (event) => {
  event.preventDefault();
  clearProblems();
  const button = document.getElementById("submit");
  button.disabled = true;
  status.textContent = "sending…";
  try {
    const created = await api("/sweeps", { method: "POST", body: body() });
    status.textContent = `sweep ${created.sweep.id}: ${created.jobs_new} new jobs, `
                         + `${created.jobs_reused} reused`;
    window.location.assign(`${ROOT}/ui/sweeps/${created.sweep.id}`);
  } catch (err) {
    status.textContent = "";
    if (err.status === 401) {
      showProblems([{ msg: "the server needs an API token: enter it in the token field at the "
                           + `top (${detailText(err.detail)})` }]);
    } else if (Array.isArray(err.detail)) {
      showProblems(err.detail);
    } else {
      showProblems([{ msg: err.message }]);
    }
  } finally {
    button.disabled = false;
  }
});
registry.ready = true;
