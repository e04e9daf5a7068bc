// The new-session form: the robots and the presets the server offers, a
// preset's values filled in when it is picked, a refused value shown at its
// field.

import { api, ApiError, type Preset } from "./api";
import { inputFor, newSessionBody, presetInputs } from "./requests";
import { $ } from "./state";
import { loadSessions } from "./sessions";

let presets: Preset[] = [];
/** What the picked preset filled in: the form sends only what differs. */
let filled: Record<string, string> = {};

function clearFieldErrors(form: HTMLFormElement): void {
  form.querySelectorAll(".field-error").forEach((e) => e.remove());
  form.querySelectorAll("[aria-invalid]").forEach((e) => e.removeAttribute("aria-invalid"));
  (form.querySelector(".error") as HTMLElement).textContent = "";
}

/** The presets from the server into the select; the one picked kept. */
async function fillPresets(form: HTMLFormElement): Promise<void> {
  const psel = form.elements.namedItem("preset") as HTMLSelectElement;
  const previous = psel.value;
  presets = await api.presets();
  psel.innerHTML = "";
  for (const p of presets) {
    const o = document.createElement("option");
    o.value = p.name;
    o.textContent = p.name;
    o.title = p.description;
    psel.append(o);
  }
  if (presets.some((p) => p.name === previous)) psel.value = previous;
  else applyPreset(form);
  describePreset(form);
}

/** The picked preset's description next to the select. */
function describePreset(form: HTMLFormElement): void {
  const name = (form.elements.namedItem("preset") as HTMLSelectElement).value;
  $("preset-description").textContent = presets.find((p) => p.name === name)?.description ?? "";
}

/** The picked preset's scenario into the form's inputs. */
function applyPreset(form: HTMLFormElement): void {
  const name = (form.elements.namedItem("preset") as HTMLSelectElement).value;
  const p = presets.find((q) => q.name === name);
  if (!p) return;
  filled = presetInputs(p);
  for (const [field, value] of Object.entries(filled)) {
    const input = form.elements.namedItem(field) as HTMLInputElement | null;
    if (!input) continue;
    input.value = value;
    input.placeholder = value === "" ? "the preset's" : "";
  }
}

/** A refusal at the field it names, or under the form. */
function showRefusal(form: HTMLFormElement, err: unknown): void {
  if (!(err instanceof ApiError)) {
    (form.querySelector(".error") as HTMLElement).textContent = String(err);
    return;
  }
  const name = err.field ? inputFor(err.field) : null;
  const input = name ? (form.elements.namedItem(name) as HTMLElement | null) : null;
  if (input) {
    input.setAttribute("aria-invalid", "true");
    const msg = document.createElement("span");
    msg.className = "field-error";
    msg.textContent = err.message;
    input.after(msg);
    input.focus();
  } else {
    (form.querySelector(".error") as HTMLElement).textContent = `${err.message}${err.field ? ` (${err.field})` : ""}`;
  }
}

/** Wires the "New session…" button and the form. */
export function initForm(): void {
  const dialog = $<HTMLDialogElement>("session-dialog");
  const form = $<HTMLFormElement>("session-form");

  $("new-session").addEventListener("click", async () => {
    clearFieldErrors(form);
    const robots = await api.robots();
    const rsel = form.elements.namedItem("robot_id") as HTMLSelectElement;
    rsel.innerHTML = robots.map((r) => `<option value="${r.id}">${r.name} (${r.kind})</option>`).join("");
    try {
      await fillPresets(form);
    } catch (err) {
      (form.querySelector(".error") as HTMLElement).textContent = `the server offers no presets: ${err instanceof Error ? err.message : String(err)}`;
    }
    dialog.showModal();
  });
  $("session-cancel").addEventListener("click", () => dialog.close());
  (form.elements.namedItem("preset") as HTMLSelectElement).addEventListener("change", () => {
    applyPreset(form);
    describePreset(form);
  });

  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    clearFieldErrors(form);
    const v = (n: string) => (form.elements.namedItem(n) as HTMLInputElement).value;
    try {
      const s = await api.createSession(newSessionBody(v, filled));
      dialog.close();
      await loadSessions(s.id);
    } catch (err) {
      showRefusal(form, err);
    }
  });
}
