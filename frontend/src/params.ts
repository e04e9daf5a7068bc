// The session's parameters, editable between trials: λ, the impedance, a
// constant fd, the accept threshold and the robustness options. Checked in
// the page first (every wrong field at once, in plain words), then sent as
// only what changed (`PATCH /sessions/{id}`); a refusal shown at the field
// the server names. Undo and the change history are beside it (sessions.ts).

import { api, ApiError, type Session } from "./api";
import { checkInputs, formFields, inputFor, paramInputs, paramsPatch, plainMessage } from "./requests";
import { $, say, state } from "./state";

/** What the form was filled with, and for which version of the session. */
let filled: Record<string, string> = {};
let filledFor = "";

/** Marks `input` wrong with `message` under it. */
export function fieldError(form: HTMLFormElement, name: string, message: string): void {
  const input = form.elements.namedItem(name) as HTMLElement | null;
  if (!input) {
    (form.querySelector(".error") as HTMLElement).textContent = message;
    return;
  }
  input.setAttribute("aria-invalid", "true");
  const msg = document.createElement("span");
  msg.className = "field-error";
  msg.textContent = message;
  input.after(msg);
}

/** Clears every field error of `form`. */
export function clearFieldErrors(form: HTMLFormElement): void {
  form.querySelectorAll(".field-error").forEach((e) => e.remove());
  form.querySelectorAll("[aria-invalid]").forEach((e) => e.removeAttribute("aria-invalid"));
  (form.querySelector(".error") as HTMLElement).textContent = "";
}

/** Fills the form from the session, unless it shows this version already (edits in progress stay). */
export function renderParamsForm(s: Session): void {
  const form = $<HTMLFormElement>("params-form");
  const key = `${s.id}|${s.updated_at}`;
  $<HTMLButtonElement>("params-apply").disabled = state.running !== null || s.status !== "active";
  $("params-apply").title = state.running !== null ? "Between trials only: the running trial keeps its parameters" : "Send the changed parameters (the next trial uses them)";
  if (key === filledFor) return;
  // The same session changed elsewhere (another tab, a station, the
  // tuner): what this page typed and did not apply yet stays where the
  // change left that field as it was; where it changed that field too,
  // the change is shown and the page says the typing was replaced.
  const sameSession = filledFor.startsWith(`${s.id}|`);
  const before = filled;
  filledFor = key;
  filled = paramInputs(s, formFields(form));
  clearFieldErrors(form);
  const kept: string[] = [];
  const replaced: string[] = [];
  for (const [name, value] of Object.entries(filled)) {
    const input = form.elements.namedItem(name) as HTMLInputElement | null;
    if (!input) continue;
    const typed = sameSession && before[name] !== undefined && input.value !== before[name];
    const label = (input.closest("label")?.firstChild?.textContent ?? name).trim();
    if (typed && value === before[name]) {
      kept.push(label);
      continue;
    }
    if (typed) replaced.push(label);
    input.value = value;
  }
  const note = [
    kept.length ? `Not applied yet, kept: ${kept.join(", ")} (Apply sends it).` : "",
    replaced.length ? `Changed elsewhere meanwhile, your typing replaced: ${replaced.join(", ")}.` : "",
  ].filter(Boolean).join(" ");
  (form.querySelector(".error") as HTMLElement).textContent = note;
  const fd = form.elements.namedItem("desired_force_n") as HTMLInputElement;
  fd.placeholder = filled.desired_force_n === "" ? "varies" : "";
}

/** Wires the form: check, send, show what the server refused. */
export function initParams(reload: (id: number) => Promise<void>): void {
  const form = $<HTMLFormElement>("params-form");
  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    const s = state.session;
    if (!s) return;
    clearFieldErrors(form);
    const v = (n: string) => (form.elements.namedItem(n) as HTMLInputElement).value;
    const fields = formFields(form);
    // A force that varies along the path shows empty, and stays as it is.
    const errors = checkInputs(v, fields, (name) => name === "desired_force_n" && filled.desired_force_n === "");
    if (Object.keys(errors).length > 0) {
      for (const [name, message] of Object.entries(errors)) fieldError(form, name, message);
      (form.querySelector(".error") as HTMLElement).textContent = `${Object.keys(errors).length} field(s) to correct: nothing was sent.`;
      return;
    }
    const body = paramsPatch(v, filled, fields);
    if (!body) {
      say("nothing changed in the parameters");
      return;
    }
    try {
      await api.patchSession(s.id, body);
      filledFor = "";
      await reload(s.id);
      say("parameters changed: the next trial uses them (↶ Undo change takes them back)");
    } catch (err) {
      if (err instanceof ApiError) {
        const name = err.field ? inputFor(err.field, fields) : null;
        if (name) fieldError(form, name, plainMessage(err.message, err.field));
        else (form.querySelector(".error") as HTMLElement).textContent = plainMessage(err.message, err.field);
      } else {
        (form.querySelector(".error") as HTMLElement).textContent = String(err);
      }
    }
  });
}
