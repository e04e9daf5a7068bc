// The login dialog and who is logged in. A server with accounts asks for a
// name and password (the login is kept on the server; its cookie is
// HttpOnly, page scripts never see it); a server with only its token asks
// for the token. The header shows who is logged in, with Log out, and the
// page hides what the person's role may not do (roles.ts).

import { api, ApiError, type Me } from "./api";
import { allows } from "./roles";
import { $, showError } from "./state";

let pending: Promise<void> | null = null;

/** Asks who is there until the server takes it (a name and password, or the token where `needs` says the server has only that); one dialog for every request waiting. */
export function askLogin(needs: "name" | "token" = "name"): Promise<void> {
  pending ??= new Promise<void>((resolve) => {
    const dialog = document.createElement("dialog");
    dialog.id = "login-dialog";
    dialog.innerHTML = `<form method="dialog">
        <h2>Log in to silc</h2>
        <div class="by-name">
          <label>Name <input name="name" autocomplete="username" maxlength="64"></label>
          <label>Password <input name="password" type="password" autocomplete="current-password" maxlength="256"></label>
        </div>
        <div class="by-token" hidden>
          <label>Token <input name="token" type="password" autocomplete="current-password"></label>
        </div>
        <p class="field-error" role="alert"></p>
        <p class="controls"><button type="submit" class="primary">Log in</button>
          <button type="button" class="switch">Use the server's token instead</button></p>
      </form>`;
    document.body.append(dialog);
    const form = dialog.querySelector("form")!;
    const error = dialog.querySelector(".field-error")!;
    const field = (n: string) => form.elements.namedItem(n) as HTMLInputElement;
    const byName = dialog.querySelector<HTMLElement>(".by-name")!;
    const byToken = dialog.querySelector<HTMLElement>(".by-token")!;
    const toggle = dialog.querySelector<HTMLButtonElement>(".switch")!;
    toggle.addEventListener("click", () => {
      byName.hidden = !byName.hidden;
      byToken.hidden = !byName.hidden;
      toggle.textContent = byName.hidden ? "Use a name and password instead" : "Use the server's token instead";
      (byName.hidden ? field("token") : field("name")).focus();
    });
    if (needs === "token") toggle.click();
    dialog.addEventListener("cancel", (e) => e.preventDefault());
    form.addEventListener("submit", async (e) => {
      e.preventDefault();
      error.textContent = "";
      const body = byName.hidden ? { token: field("token").value } : { name: field("name").value.trim(), password: field("password").value };
      try {
        await api.login(body);
        dialog.close();
        dialog.remove();
        pending = null;
        await showWho();
        resolve();
      } catch (err) {
        error.textContent = err instanceof ApiError ? err.message : String(err);
        field("password").value = "";
      }
    });
    dialog.showModal();
  });
  return pending;
}

/** Who is logged in, in the header (with Log out), and the page shown for their role. */
export async function showWho(): Promise<Me> {
  const me = await api.me();
  document.body.dataset.role = me.role;
  const who = $("who");
  who.hidden = !me.guarded;
  who.textContent = me.name ? `${me.name} · ${me.role}` : me.via === "server_token" ? "the server's token · admin" : "";
  who.title = me.name ? `Logged in as ${me.name}, ${me.role}: the page shows what the role may do` : "Logged in with the server's token: everything";
  $("logout").hidden = !me.guarded;
  // The parameters stay in sight, read only, for those who may not change them.
  for (const fs of document.querySelectorAll<HTMLFieldSetElement>("#params-form fieldset")) fs.disabled = !allows(me.role, "engineer");
  return me;
}

export function initLogin(): void {
  $("logout").addEventListener("click", async () => {
    try {
      await api.logout();
    } catch (e) {
      showError(e);
    }
    location.reload();
  });
}
