// A question in the page instead of the browser's confirm box: its own
// words on each button, Escape or Cancel answering null (nothing happens).

/** One answer: its button's label and the value it gives. */
export interface Choice<T> { label: string; value: T; primary?: boolean }

/** Asks `question` with `choices`; resolves to the chosen value, or null on Cancel/Escape. */
export function ask<T>(title: string, question: string, choices: Choice<T>[]): Promise<T | null> {
  const dialog = document.createElement("dialog");
  dialog.className = "ask";
  dialog.setAttribute("aria-labelledby", "ask-title");
  const h = document.createElement("h2");
  h.id = "ask-title";
  h.textContent = title;
  const p = document.createElement("p");
  p.textContent = question;
  const menu = document.createElement("menu");
  dialog.append(h, p, menu);
  return new Promise((resolve) => {
    let answer: T | null = null;
    const cancel = document.createElement("button");
    cancel.type = "button";
    cancel.textContent = "Cancel";
    cancel.addEventListener("click", () => dialog.close());
    menu.append(cancel);
    for (const c of choices) {
      const b = document.createElement("button");
      b.type = "button";
      b.textContent = c.label;
      if (c.primary) b.className = "primary";
      b.addEventListener("click", () => {
        answer = c.value;
        dialog.close();
      });
      menu.append(b);
    }
    dialog.addEventListener("close", () => {
      dialog.remove();
      resolve(answer);
    });
    document.body.append(dialog);
    dialog.showModal();
    (menu.querySelector(".primary") as HTMLElement | null)?.focus();
  });
}
