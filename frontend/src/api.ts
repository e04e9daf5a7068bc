// The server's REST API, typed from its OpenAPI document: the schemas are
// generated into api-types.ts (`npm run gen:api`, from openapi.json), and
// the types here are their aliases. Written by hand only what the document
// calls a bare JSON object (a shape, a profile): there the document has no
// schema, so the fields the UI reads are declared here, on top of the
// generated type.

import type { components } from "./api-types";

export type Schemas = components["schemas"];
/** A generated schema with the fields it leaves as bare objects narrowed. */
type With<T, K> = Omit<T, keyof K> & K;

// --- by hand: what the document leaves as bare objects ---

/** The learner's robustness tools (`null`: off): the document's `Robustness`. */
export type Robustness = Schemas["Robustness"];
/** A session's safety limits: the document's `SafetyConfig`. */
export type Safety = Schemas["SafetyConfig"];
/** An obstacle's shape (the document: an object, described in words). */
export interface Shape { kind: "rectangle" | "circle"; center_m: [number, number]; size_m?: [number, number]; radius_m?: number }
/** One axis of a learned profile (the document: an object, described in words). */
export interface ProfileData { grid: { length: number; cell: number }; values: number[] }

// --- the document's schemas ---

/** A nominal path. */
export type PathSpec = Schemas["PathSpec"];
/** A session's parameters as one flat document: a simulated robot's scenario, or a real robot's model alone. */
export type Scenario = Schemas["ScenarioConfig"] | Schemas["TeachingSession"];
/** A function of `s` (`fd(s)`, `ke(s)`, `x0(s)`). */
export type SpatialFunction = Schemas["SpatialFunction"];

export type Robot = Schemas["RobotOut"];
/** `pass` is a string in the document, "`above` or `below`". */
export type Obstacle = With<Schemas["ObstacleOut"], { shape: Shape; pass: "above" | "below" }>;
export type Session = With<Schemas["SessionOut"], { obstacles: Obstacle[] }>;
export type Trial = Schemas["TrialOut"];
/** A parameter or obstacle change (`what` is an object in the document). */
/** Who made a change where it was not a person's edit: a tuning a person applied, or the tuner itself (`auto`). */
export type ChangeBy = { tuning?: { tuning: number; trial: number }; tuner?: { tuning: number; trial: number } };
export type Change = With<Schemas["ChangeOut"], { what: { changed?: string[]; fields?: { field: string; from: unknown; to: unknown }[]; added?: number; moved?: number; removed?: number; by?: ChangeBy } }>;
export type Profile = With<Schemas["ProfileOut"], { path: PathSpec; profiles: ProfileData[] }>;
export type Accepted = With<Schemas["AcceptedOut"], { path: { path: PathSpec; profiles: ProfileData[] } }>;
export type SweepOut = Schemas["SweepOut"];
/** The stiffness estimated from the trials, or why none (part of a sweep's result). */
export type SweepEnvironment = Schemas["SweepEnvironment"];
export type UrdfEntry = Schemas["UrdfEntry"];
export type Tuning = Schemas["TuningOut"];
/** A settled tuning's report: the robot as identified, the parameters recommended. */
export type TuningReport = Schemas["TuningReport"];
/** What an identification trial would make the robot do. */
export type Identification = Schemas["IdentificationOut"];
/** How a robot realises its reference, as the tuner identified it. */
export type TunedResponse = Schemas["Response"];
/** The impedance a robot showed in a trial, against the session's, or why the trial cannot tell. */
export type RealisedImpedance = Schemas["Told"];
/** Parameters the tuner tried, with the true force error per trial on the model. */
export type Scored = Schemas["Scored"];
/** How a joint trajectory holds the arm's joint limits (the export's `x-silc-joint-timing` header). */
export type JointTiming = Schemas["JointTiming"];
/** Every sample of a trial, by columns. */
export type Samples = Schemas["SampleColumns"];
/** One sample, as the live stream sends it. */
export type Sample = Schemas["Sample"];
/** A built-in scenario a session can start from. */
export type Preset = Schemas["PresetOut"];
/** An accepted path of the fleet's library. */
export type LibraryEntry = Schemas["LibraryOut"];
/** An event of the audit. */
export type AuditEntry = With<Schemas["AuditOut"], { detail: Record<string, unknown> | null }>;
/** Who the page is logged in as, and with which role. */
export type Me = With<Schemas["MeOut"], { role: "viewer" | "operator" | "engineer" | "admin" }>;
export type SessionIn = Schemas["SessionIn"];
export type SessionPatch = Schemas["SessionPatch"];
export type TrialIn = Schemas["TrialIn"];
export type AcceptIn = Schemas["AcceptIn"];
export type SweepIn = Schemas["SweepIn"];
/** The body of `POST /obstacles` (the document: an object). */
export type ObstacleIn = Omit<Obstacle, "id">;
export type ErrorBody = Schemas["ErrorBody"];

/** An error answered by the server: `{"error": {"code", "message", "field"}}`. */
export class ApiError extends Error {
  constructor(public status: number, public code: string, message: string, public field: string | null, public pointsS: number[] | null = null) {
    super(message);
  }
}

/** Reads an error response into an ApiError (any body, even not JSON). */
export async function toApiError(res: Response): Promise<ApiError> {
  try {
    const body = (await res.json()) as Partial<ErrorBody> | null;
    const e: Partial<ErrorBody["error"]> = body?.error ?? {};
    return new ApiError(res.status, e.code ?? "error", e.message ?? res.statusText, e.field ?? null, e.points_s_m ?? null);
  } catch {
    return new ApiError(res.status, "error", res.statusText || `HTTP ${res.status}`, null);
  }
}

export const base = "/api/v1";

/** What to do when the server asks who is there (the login dialog). */
let unauthorized: ((needs: "name" | "token") => Promise<void>) | null = null;

/** What to do when an edit is refused as made against a stale view (412): show the session as it is. */
let stale: ((sessionId: number) => void) | null = null;

export function whenStale(f: (sessionId: number) => void): void {
  stale = f;
}

/** Sets what to do when a request is answered 401: log in (with a name and password, or the server's token, as the answer's field says), then it is asked again. */
export function whenUnauthorized(f: (needs: "name" | "token") => Promise<void>): void {
  unauthorized = f;
}

/**
 * Each session's version as last read (its ETag): an edit of it carries it
 * as `If-Match`, so the server refuses (412 `stale`) what was made against
 * a view another tab, station or script has changed since.
 */
const versions = new Map<number, number>();

/** The session a path is about, if it is one's. */
function sessionOf(path: string): number | null {
  const m = path.match(/^\/sessions\/(\d+)/);
  return m ? Number(m[1]) : null;
}

export async function request<T>(method: string, path: string, body?: unknown, fetcher: typeof fetch = fetch): Promise<T> {
  const init: RequestInit = { method, headers: {} };
  const sid = sessionOf(path);
  // An edit of a session (not a trial's start or stop: those follow the robot).
  const edit = method !== "GET" && sid !== null && !/\/trials(\/\d+\/stop)?$/.test(path) && !/\/(accept|sweeps|live)/.test(path);
  const known = sid !== null ? versions.get(sid) : undefined;
  if (edit && known !== undefined) (init.headers as Record<string, string>)["If-Match"] = `"v${known}"`;
  if (body !== undefined) {
    init.body = JSON.stringify(body);
    (init.headers as Record<string, string>)["Content-Type"] = "application/json";
  }
  let res = await fetcher(base + path, init);
  if (res.status === 401 && unauthorized && path !== "/login" && path !== "/logout") {
    // The server has accounts or a token: log in once, then ask again.
    const err = await toApiError(res.clone());
    await unauthorized(err.field === "token" ? "token" : "name");
    res = await fetcher(base + path, init);
  }
  const tag = res.headers.get("ETag");
  const version = tag?.match(/^"v(\d+)"$/)?.[1];
  if (sid !== null && version !== undefined && res.ok) versions.set(sid, Number(version));
  if (res.status === 412 && sid !== null) {
    // Made against a stale view: nothing was applied; the page shows the
    // session as it is now.
    const err = await toApiError(res);
    stale?.(sid);
    throw err;
  }
  if (!res.ok) throw await toApiError(res);
  if (res.status === 204) return undefined as T;
  return (await res.json()) as T;
}

/** The version of session `id` as last read, for the live stream's `changed` (newer: read it again). */
export function knownVersion(id: number): number | null {
  return versions.get(id) ?? null;
}

export const api = {
  login: (body: { token: string } | { name: string; password: string }) => request<void>("POST", "/login", body),
  logout: () => request<void>("POST", "/logout", {}),
  me: () => request<Me>("GET", "/me"),
  library: (q: URLSearchParams) => request<LibraryEntry[]>("GET", `/accepted-paths?${q}`),
  audit: (q: URLSearchParams) => request<AuditEntry[]>("GET", `/events?${q}`),
  presets: () => request<Preset[]>("GET", "/presets"),
  robots: () => request<Robot[]>("GET", "/robots"),
  sessions: () => request<Session[]>("GET", "/sessions"),
  session: (id: number) => request<Session>("GET", `/sessions/${id}`),
  createSession: (body: SessionIn) => request<Session>("POST", "/sessions", body),
  patchSession: (id: number, body: SessionPatch) => request<Session>("PATCH", `/sessions/${id}`, body),
  trials: (id: number) => request<Trial[]>("GET", `/sessions/${id}/trials`),
  trial: (id: number, n: number) => request<Trial>("GET", `/sessions/${id}/trials/${n}`),
  startTrial: (id: number, body: TrialIn = {}) => request<Trial>("POST", `/sessions/${id}/trials`, body),
  stopTrial: (id: number, n: number) => request<Trial>("POST", `/sessions/${id}/trials/${n}/stop`, {}),
  stopRobot: (robotId: number) => request<Schemas["RobotStopOut"]>("POST", `/robots/${robotId}/stop`, {}),
  undo: (id: number) => request<{ undone: Change; session: Session }>("POST", `/sessions/${id}/undo`, {}),
  changes: (id: number) => request<Change[]>("GET", `/sessions/${id}/changes`),
  discardTrial: (id: number, n: number) => request<Trial>("POST", `/sessions/${id}/trials/${n}/discard`, {}),
  profile: (id: number, n: number) => request<Profile>("GET", `/sessions/${id}/profiles/${n}`),
  samples: (id: number, n: number) => request<Samples>("GET", `/sessions/${id}/trials/${n}/samples`),
  accept: (id: number, body: AcceptIn = {}) => request<Accepted>("POST", `/sessions/${id}/accept`, body),
  reset: (id: number) => request<Session>("POST", `/sessions/${id}/reset`, {}),
  accepted: (id: number) => request<Accepted[]>("GET", `/sessions/${id}/accepted-paths`),
  addObstacle: (id: number, o: ObstacleIn) => request<Obstacle>("POST", `/sessions/${id}/obstacles`, o),
  moveObstacle: (id: number, oid: number, shape: Partial<Shape>) => request<Obstacle>("PATCH", `/sessions/${id}/obstacles/${oid}`, { shape }),
  deleteObstacle: (id: number, oid: number) => request<void>("DELETE", `/sessions/${id}/obstacles/${oid}`),
  urdfs: () => request<UrdfEntry[]>("GET", "/urdfs"),
  reach: (arm: string, q: URLSearchParams) => request<Schemas["ReachReport"]>("GET", `/urdfs/${encodeURIComponent(arm)}/reach?${q}`),
  sweeps: (id: number) => request<SweepOut[]>("GET", `/sessions/${id}/sweeps`),
  sweep: (id: number, sid: number) => request<SweepOut>("GET", `/sessions/${id}/sweeps/${sid}`),
  startSweep: (id: number, body: SweepIn) => request<SweepOut>("POST", `/sessions/${id}/sweeps`, body),
  tuning: (id: number) => request<Tuning>("GET", `/sessions/${id}/tuning`),
  startTuning: (id: number) => request<Tuning>("POST", `/sessions/${id}/tuning`, {}),
  applyTuning: (id: number) => request<Session>("POST", `/sessions/${id}/tuning/apply`, {}),
  identification: (id: number) => request<Identification>("GET", `/sessions/${id}/identification`),
};
