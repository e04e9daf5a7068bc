// Who is logged in, and what their role may do: the page hides what it may
// not (each control marked `data-needs="operator|engineer|admin"`, hidden by
// the stylesheet under `body[data-role]`), and a keyboard shortcut presses
// only what the role may press. The server checks every request anyway.

export type Role = "viewer" | "operator" | "engineer" | "admin";

const ORDER: Role[] = ["viewer", "operator", "engineer", "admin"];

/** Whether `role` may do what `needs` asks (each role all of the one before). */
export function allows(role: Role, needs: string | undefined): boolean {
  if (!needs) return true;
  const n = ORDER.indexOf(needs as Role);
  return n < 0 ? false : ORDER.indexOf(role) >= n;
}

/** The role the page is shown for (an open station's: admin). */
export function pageRole(doc: Document = document): Role {
  const r = doc.body.dataset.role as Role | undefined;
  return r && ORDER.includes(r) ? r : "admin";
}

/** Whether the page's role may use `el`: it and every element around it. */
export function permitted(el: Element): boolean {
  const role = pageRole(el.ownerDocument);
  for (let e: Element | null = el; e; e = e.parentElement) {
    const needs = (e as HTMLElement).dataset?.needs;
    if (needs && !allows(role, needs)) return false;
  }
  return true;
}
