// The login dialog: when the server has a token, the page asks for it once;
// the server keeps it in an HttpOnly cookie (page scripts never see it).

import { api, ApiError } from "./api";

let pending: Promise<void> | null = null;

/** Asks for the token until the server takes it; one dialog for every request waiting. */
export function askToken(): Promise<void> {
  pending ??= new Promise<void>((resolve) => {
    const dialog = document.createElement("dialog");
    dialog.id = "login-dialog";
    dialog.innerHTML = `<form method="dialog">
        <h2>This silc server needs its token</h2>
        <label>Token <input name="token" type="password" autocomplete="current-password" required></label>
        <p class="field-error" role="alert"></p>
        <button type="submit">Log in</button>
      </form>`;
    document.body.append(dialog);
    const form = dialog.querySelector("form")!;
    const error = dialog.querySelector(".field-error")!;
    dialog.addEventListener("cancel", (e) => e.preventDefault());
    form.addEventListener("submit", async (e) => {
      e.preventDefault();
      const token = (form.elements.namedItem("token") as HTMLInputElement).value;
      try {
        await api.login(token);
        dialog.close();
        dialog.remove();
        pending = null;
        resolve();
      } catch (err) {
        error.textContent = err instanceof ApiError ? err.message : String(err);
      }
    });
    dialog.showModal();
  });
  return pending;
}
