// The keyboard: a shortcut for each main action (shown on its button) and
// the help overlay (`?`) that lists them. Escape stops a trial anywhere
// (sessions.ts); the workspace's own keys are workspace.ts's.

import { permitted } from "./roles";
import { $ } from "./state";

/** The action of each key: the button it presses. */
const KEYS: Record<string, string> = { s: "start", d: "demo", a: "accept", u: "undo", n: "new-session", f: "fit" };

/** Whether a key press belongs to a field or a dialog rather than to the page. */
function typing(e: KeyboardEvent): boolean {
  const t = e.target as HTMLElement | null;
  if (!t) return false;
  if (t.closest("dialog[open]")) return true;
  return t.isContentEditable || ["INPUT", "TEXTAREA", "SELECT"].includes(t.tagName);
}

export function initKeys(): void {
  const help = $<HTMLDialogElement>("help-dialog");
  $("help").addEventListener("click", () => help.showModal());
  $("help-close").addEventListener("click", () => help.close());
  document.addEventListener("keydown", (e) => {
    if (e.ctrlKey || e.metaKey || e.altKey || typing(e) || document.querySelector("dialog[open]")) return;
    if (e.key === "?") {
      e.preventDefault();
      help.showModal();
      return;
    }
    const id = KEYS[e.key.toLowerCase()];
    if (!id) return;
    const b = $<HTMLButtonElement>(id);
    if (b && !b.disabled && permitted(b)) {
      e.preventDefault();
      b.click();
    }
  });
}
