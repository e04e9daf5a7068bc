// The library and the audit, each a page of its own (`?view=library`,
// `?view=audit`): the fleet's accepted paths searched by name, cell, robot
// and date, each linking to its session (its trials) and exported from
// here; and who did what, where and when, filterable, each linking to the
// session. Their filters are in the URL, so a search can be sent on.

import { api, ApiError, type LibraryEntry, type AuditEntry } from "./api";
import { exportFileName, exportQuery, plainMessage } from "./requests";
import { $, say, showError } from "./state";

/** The page the URL asks for: the session's (the default), the library or the audit. */
export function currentView(search: string = location.search): "session" | "library" | "audit" {
  const v = new URLSearchParams(search).get("view");
  return v === "library" || v === "audit" ? v : "session";
}

/** The filters of `form` that are set, as a query (the URL's and the API's). */
export function filterQuery(form: HTMLFormElement): URLSearchParams {
  const q = new URLSearchParams();
  for (const el of Array.from(form.elements) as HTMLInputElement[]) {
    if (!el.name || el.value.trim() === "") continue;
    q.set(el.name, el.value.trim());
  }
  return q;
}

/** Fills `form` from the URL's query. */
function fillFrom(form: HTMLFormElement, q: URLSearchParams): void {
  for (const el of Array.from(form.elements) as HTMLInputElement[]) {
    if (el.name && q.has(el.name)) el.value = q.get(el.name)!;
  }
}

function cell(text: string, title?: string): HTMLTableCellElement {
  const td = document.createElement("td");
  td.textContent = text;
  if (title) td.title = title;
  return td;
}

function sessionLink(id: number, name: string): HTMLTableCellElement {
  const td = document.createElement("td");
  const a = document.createElement("a");
  a.href = `?session=${id}`;
  a.textContent = name;
  a.title = `Open session ${id}: its trials, its accepted paths`;
  td.append(a);
  return td;
}

/** Shows the page the URL asks for, and fills it. */
export function initViews(): void {
  const view = currentView();
  document.body.dataset.view = view;
  $("library-view").hidden = view !== "library";
  $("audit-view").hidden = view !== "audit";
  for (const m of document.querySelectorAll<HTMLElement>("main.layout")) m.hidden = view !== "session";
  const search = (id: string, run: (q: URLSearchParams) => Promise<void>) => {
    const form = $<HTMLFormElement>(id);
    fillFrom(form, new URLSearchParams(location.search));
    form.addEventListener("submit", (e) => {
      e.preventDefault();
      const q = filterQuery(form);
      history.replaceState(null, "", `?view=${view}${q.size ? `&${q}` : ""}`);
      run(q).catch(showError);
    });
    run(filterQuery(form)).catch(showError);
  };
  if (view === "library") {
    $("library-export-settings").textContent = exportSettings();
    search("library-form", showLibrary);
  }
  if (view === "audit") search("audit-form", showAudit);
}

/** Entries a page holds (the server's default `limit`): a full page may have older ones after it. */
const PAGE = 100;

/**
 * Fills table `table` with a row per entry `fetch` finds (newest first),
 * and `count` under it; a refusal beside the form. A full page offers
 * Show older: the page after its last entry (`before` its id), appended.
 */
async function listInto<T extends { id: number }>(view: "library" | "audit", fetch: (before?: number) => Promise<T[]>, row: (x: T) => HTMLTableRowElement, count: (n: number, more: boolean) => string): Promise<void> {
  const error = $(`${view}-error`);
  const older = $<HTMLButtonElement>(`${view}-older`);
  const body = $<HTMLTableElement>(`${view}-table`).tBodies[0];
  let shown = 0;
  const page = async (before?: number): Promise<void> => {
    error.textContent = "";
    let found: T[];
    try {
      found = await fetch(before);
    } catch (e) {
      if (e instanceof ApiError) error.textContent = plainMessage(e.message, e.field);
      throw e;
    }
    if (before === undefined) body.replaceChildren(...found.map(row));
    else body.append(...found.map(row));
    shown += found.length;
    const more = found.length >= PAGE;
    older.hidden = !more;
    older.onclick = more ? () => void page(found[found.length - 1].id).catch(showError) : null;
    $(`${view}-count`).textContent = count(shown, more);
  };
  await page();
}

/** The search `q`, its entries older than the one of id `before` where given. */
function withBefore(q: URLSearchParams, before?: number): URLSearchParams {
  const next = new URLSearchParams(q);
  if (before !== undefined) next.set("before", String(before));
  return next;
}

function showLibrary(q: URLSearchParams): Promise<void> {
  return listInto(
    "library",
    (before) => api.library(withBefore(q, before)),
    (p: LibraryEntry) => {
      const tr = document.createElement("tr");
      tr.dataset.path = String(p.id);
      const name = p.name ? `“${p.name}” v${p.version}` : `v${p.version}`;
      tr.append(
        cell(p.created_at.replace("T", " ").replace(/\.\d+Z$/, "")),
        cell(name, p.comment ?? undefined),
        sessionLink(p.session_id, p.session_name),
        cell(p.robot_name),
        cell(p.trial_number != null ? `#${p.trial_number}` : "–"),
        exportCell(p),
      );
      return tr;
    },
    (n, more) => (n === 0 ? "No accepted path matches." : `${n} accepted path(s), newest first${more ? "; there may be older ones" : ""}.`),
  );
}

/** What an export from the library is made with: the session page's export settings, said. */
function exportSettings(): string {
  const form = $<HTMLFormElement>("export-form");
  const v = (n: string) => (form.elements.namedItem(n) as HTMLInputElement | null)?.value.trim() ?? "";
  const frame = ["x_m", "y_m", "z_m"].map(v);
  const placed = frame.some((x) => x !== "") ? `, the path placed at (${frame.map((x) => x || "0").join(", ")}) m` : "";
  const arm = `, joint trajectories (and URScript) solved for ${v("arm") || "the built-in two-link arm"}`;
  return `Exports are timed with the session page's export settings: v max ${v("v") || "–"} m/s, a max ${v("a") || "–"} m/s², j max ${v("j") || "none"}, a sample every ${v("dt") || "–"} s${placed}${arm}.`;
}

/** A format and a Download for one accepted path (the export form's other settings: speed, frame, arm). */
function exportCell(p: LibraryEntry): HTMLTableCellElement {
  const td = document.createElement("td");
  td.dataset.needs = "engineer";
  const format = document.createElement("select");
  format.setAttribute("aria-label", `Export format of accepted path ${p.id}`);
  // The formats are the export form's own (one list: a joint trajectory
  // too, solved for the arm that form chose).
  const formats = $<HTMLFormElement>("export-form").elements.namedItem("format") as HTMLSelectElement;
  for (const o of formats.options) format.append(Object.assign(document.createElement("option"), { value: o.value, textContent: o.textContent }));
  const go = document.createElement("button");
  go.type = "button";
  go.textContent = "Download";
  go.addEventListener("click", () => exportPath(p, format.value).catch(showError));
  td.append(format, " ", go);
  return td;
}

async function exportPath(p: LibraryEntry, format: string): Promise<void> {
  const form = $<HTMLFormElement>("export-form");
  const v = (n: string) => (n === "format" ? format : ((form.elements.namedItem(n) as HTMLInputElement | null)?.value ?? ""));
  const res = await fetch(`/api/v1/accepted-paths/${p.id}/export?${exportQuery(v)}`);
  if (!res.ok) {
    const body = await res.json().catch(() => null);
    $("library-error").textContent = body?.error?.message ?? `export refused (${res.status})`;
    return;
  }
  const link = document.createElement("a");
  link.href = URL.createObjectURL(await res.blob());
  link.download = exportFileName(p.session_id, p.version, format, v("arm"));
  link.click();
  URL.revokeObjectURL(link.href);
  say(`exported accepted path ${p.name ?? ""} v${p.version} of ${p.session_name} as ${format} (${link.download})`);
}

/** What an audit entry says was done, in words. */
export function describeEvent(e: Pick<AuditEntry, "kind" | "detail">): string {
  const d = (e.detail ?? {}) as Record<string, unknown>;
  const n = d.trial ?? d.number;
  switch (e.kind) {
    case "accept":
      return `accepted path v${d.version ?? "?"}${d.name ? ` “${d.name}”` : ""}`;
    case "trial_started":
      return `started trial ${n ?? "?"}`;
    case "trial_ended":
      // An abort says why (stopped by the operator, a limit, a lost link).
      return `trial ${n ?? "?"} ended${d.status ? ` (${d.status}${d.reason ? `: ${String(d.reason)}` : ""})` : ""}`;
    case "trial_discarded":
      return `discarded trial ${n ?? "?"}`;
    case "stop_requested":
      return `stopped trial ${n ?? "?"} from ${d.station ?? "another cell"}`;
    case "parameters": {
      // A rename or an archive is stored as a change of the session too:
      // said as what it was, the parameters only where they changed.
      const changed = Array.isArray(d.changed) ? (d.changed as string[]) : [];
      const before = (d.before ?? {}) as Record<string, unknown>;
      const words: string[] = [];
      if (changed.includes("status")) words.push(before.status === "active" ? "archived the session" : "made the session active again");
      if (changed.includes("name")) words.push(`renamed it (was “${String(before.name ?? "?")}”)`);
      const by = d.by as { tuner?: { trial?: number }; tuning?: { trial?: number } } | undefined;
      const what = by?.tuner ? `applied its recommendation from trial ${by.tuner.trial ?? "?"}` : by?.tuning ? `applied the tuning from trial ${by.tuning.trial ?? "?"}` : "changed the parameters";
      if (changed.length === 0 || changed.some((c) => c !== "status" && c !== "name")) words.push(what);
      return words.join("; ");
    }
    case "obstacle":
      return "changed the obstacles";
    case "undo":
      return `undid a change${d.kind === "obstacle" ? " of the obstacles" : d.kind === "parameters" ? " of the parameters" : ""}`;
    case "tuning":
      // A tuning's end: what the tuner made of the trial.
      return `the tuner on trial ${d.trial ?? "?"}: ${String(d.status ?? "?")}${d.reason ? ` (${String(d.reason)})` : ""}`;
    case "created":
      return "created the session";
    default:
      return e.kind.replace(/_/g, " ");
  }
}

/** A change the tuner made itself (`tuning: auto`), not a person. */
function tunersOwn(e: Pick<AuditEntry, "kind" | "detail">): boolean {
  const by = (e.detail as { by?: { tuner?: unknown } } | null)?.by;
  return e.kind === "parameters" && by?.tuner !== undefined;
}

function showAudit(q: URLSearchParams): Promise<void> {
  return listInto(
    "audit",
    (before) => api.audit(withBefore(q, before)),
    (e: AuditEntry) => {
      const tr = document.createElement("tr");
      tr.dataset.event = String(e.id);
      tr.append(
        cell(e.at.replace("T", " ").replace(/Z$/, "")),
        cell(e.person ?? (tunersOwn(e) ? "the tuner" : "–"), e.person ? undefined : tunersOwn(e) ? "the tuner applied its recommendation itself (tuning: auto)" : "nobody logged in (an open station, the server's token, or the server itself)"),
        cell(describeEvent(e), JSON.stringify(e.detail)),
        sessionLink(e.session_id, e.session_name),
        cell(e.robot_name),
        cell((e.by ?? "–").split(" (")[0], e.by ?? undefined),
      );
      return tr;
    },
    (n, more) => (n === 0 ? "Nothing matches." : `${n} event(s), newest first${more ? "; there may be older ones" : ""}.`),
  );
}
