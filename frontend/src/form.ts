// The new-session form: the robots and the presets the server offers, a
// preset's values filled in when it is picked; checked in the page first
// (every wrong field at once, in plain words), a refused value shown at its
// field.

import { api, ApiError, type Preset, type Robot } from "./api";
import { checkInputs, formFields, inputFor, newSessionBody, plainMessage, presetInputs, proposeName } from "./requests";
import { clearFieldErrors, fieldError } from "./params";
import { $ } from "./state";
import { loadSessions } from "./sessions";

let presets: Preset[] = [];
/** What the picked preset filled in: the form sends only what differs. */
let filled: Record<string, string> = {};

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

/** The robots offered in the form. */
let robots: Pick<Robot, "id" | "name" | "kind" | "surface_tasks">[] = [];

/** A surface task (the preset presses on a surface). */
function onSurface(p: Preset): boolean {
  const env = p.scenario.environment as { kind?: string } | undefined;
  return env?.kind === "surface";
}

/**
 * For a robot whose kind takes no surface tasks yet (a Franka arm reaches a
 * surface task's start stiffly, inside the surface: docs/src/franka.md), a
 * teaching preset. The operator may still pick one; the description says
 * why it was changed.
 */
function suitPreset(form: HTMLFormElement): void {
  const rsel = form.elements.namedItem("robot_id") as HTMLSelectElement;
  const psel = form.elements.namedItem("preset") as HTMLSelectElement;
  const robot = robots.find((r) => String(r.id) === rsel.value);
  const picked = presets.find((p) => p.name === psel.value);
  if (!robot || robot.surface_tasks || !picked || !onSurface(picked)) return;
  const teaching = presets.find((p) => !onSurface(p));
  if (!teaching) return;
  psel.value = teaching.name;
  applyPreset(form);
  describePreset(form);
  $("preset-description").textContent += ` (Picked for ${robot.name}: surface presets are not for a ${robot.kind} robot yet, see the book's chapter on it.)`;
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
  filled = presetInputs(p, formFields(form));
  for (const [field, value] of Object.entries(filled)) {
    const input = form.elements.namedItem(field) as HTMLInputElement | null;
    if (!input) continue;
    input.value = value;
    input.placeholder = value === "" ? "the preset's" : "";
  }
}

/** A refusal at the field it names, in plain words, or under the form. */
function showRefusal(form: HTMLFormElement, err: unknown): void {
  if (!(err instanceof ApiError)) {
    (form.querySelector(".error") as HTMLElement).textContent = String(err);
    return;
  }
  const name = err.field ? inputFor(err.field, formFields(form)) : null;
  const text = plainMessage(err.message, err.field);
  if (name && form.elements.namedItem(name)) {
    fieldError(form, name, text);
    (form.elements.namedItem(name) as HTMLElement).focus();
  } else {
    (form.querySelector(".error") as HTMLElement).textContent = text;
  }
}

/**
 * The inputs the form may leave empty: a field the preset gave no value for
 * (a longer path, a varying force: the preset's own is kept), the force
 * limit (the robot's).
 */
function mayBeEmpty(name: string): boolean {
  return name === "force_limit_n" || (filled[name] ?? "") === "";
}

/** The operator typed a name: it is kept when the preset changes. */
let nameTouched = false;

/** A name no session has yet, from the preset and the time, unless the operator typed one. */
async function proposeNameFor(form: HTMLFormElement): Promise<void> {
  if (nameTouched) return;
  const taken = (await api.sessions()).map((s) => s.name);
  // The preset as it is once the list came (it may have changed meanwhile).
  const preset = (form.elements.namedItem("preset") as HTMLSelectElement).value;
  if (!nameTouched) (form.elements.namedItem("name") as HTMLInputElement).value = proposeName(preset, taken, new Date());
}

/** Wires the "New session…" button and the form. */
export function initForm(): void {
  const dialog = $<HTMLDialogElement>("session-dialog");
  const form = $<HTMLFormElement>("session-form");

  $("new-session").addEventListener("click", async () => {
    clearFieldErrors(form);
    robots = await api.robots();
    const rsel = form.elements.namedItem("robot_id") as HTMLSelectElement;
    // A robot's name is anyone's text: set as text, never as markup.
    rsel.replaceChildren(...robots.map((r) => {
      const o = document.createElement("option");
      o.value = String(r.id);
      o.textContent = `${r.name} (${r.kind})`;
      return o;
    }));
    try {
      await fillPresets(form);
      suitPreset(form);
      nameTouched = false;
      await proposeNameFor(form);
    } catch (err) {
      (form.querySelector(".error") as HTMLElement).textContent = `the server offers no presets: ${err instanceof Error ? err.message : String(err)}`;
    }
    dialog.showModal();
  });
  $("session-cancel").addEventListener("click", () => dialog.close());
  (form.elements.namedItem("preset") as HTMLSelectElement).addEventListener("change", () => {
    applyPreset(form);
    describePreset(form);
    proposeNameFor(form).catch(() => {});
  });
  (form.elements.namedItem("name") as HTMLInputElement).addEventListener("input", () => (nameTouched = true));
  (form.elements.namedItem("robot_id") as HTMLSelectElement).addEventListener("change", () => suitPreset(form));

  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    clearFieldErrors(form);
    const v = (n: string) => (form.elements.namedItem(n) as HTMLInputElement).value;
    const errors = checkInputs(v, formFields(form), mayBeEmpty);
    if (Object.keys(errors).length > 0) {
      for (const [name, message] of Object.entries(errors)) fieldError(form, name, message);
      (form.querySelector(".error") as HTMLElement).textContent = `${Object.keys(errors).length} field(s) to correct: nothing was sent.`;
      (form.querySelector("[aria-invalid]") as HTMLElement | null)?.focus();
      return;
    }
    try {
      const s = await api.createSession(newSessionBody(v, formFields(form), filled));
      dialog.close();
      await loadSessions(s.id);
    } catch (err) {
      showRefusal(form, err);
    }
  });
}
