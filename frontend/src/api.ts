// The server's REST API, typed as the UI uses it.

export interface Robot { id: number; name: string; kind: string; connected: boolean; busy: boolean }
export interface Shape { kind: "rectangle" | "circle"; center_m: [number, number]; size_m?: [number, number]; radius_m?: number }
export interface Obstacle { id: number; shape: Shape; pass: "above" | "below" }
export interface Session {
  id: number; name: string; robot_id: number; status: string; epoch: number;
  scenario: { path: { points: number[][] }; [k: string]: unknown };
  safety: { force_n?: { value: number } };
  accept_threshold_n: number; obstacles: Obstacle[]; trials: number; trial_running: boolean;
}
export interface Trial {
  number: number; kind: string; status: string; abort_reason: string | null; epoch: number;
  samples: number; speed_m_s: number | null; mean_abs_force_error_n: number | null;
  rms_force_error_n: number | null; max_abs_force_error_n: number | null; suggest_accept: boolean;
}
export interface ProfileData { grid: { length: number; cell: number }; values: number[] }
export interface Profile { trial: number | null; path: { points: number[][] }; profiles: ProfileData[] }
export interface Accepted { id: number; version: number; trial_number: number | null; created_at: string; name: string | null; comment: string | null; path: { path: { points: number[][] }; profiles: ProfileData[] } }
export interface SweepOut {
  id: number; session_id: number; status: string; progress: number;
  backend: string | null; device: string | null; error: string | null; seconds: number | null;
  result: { report: import("./heatmap").SweepReport; environment: SweepEnvironment } | null;
}
export interface SweepEnvironment {
  source: "estimate" | "scenario"; reason?: string; trials?: number[];
  summary?: { confident_fraction: number; stiffness_median_n_m: number; stiffness_min_n_m: number; stiffness_max_n_m: number };
  s_m?: number[]; stiffness_n_m?: number[]; confident?: boolean[];
}
export interface UrdfEntry { name: string; robot: string | null; joints: string[]; error: string | null }
export interface Samples { count: number; t_s: number[]; s_m: number[]; x_m: number[]; f_n: number[]; reference_m: number[] }

/** An error answered by the server: `{"error": {"code", "message", "field"}}`. */
export class ApiError extends Error {
  constructor(public status: number, public code: string, message: string, public field: string | null) {
    super(message);
  }
}

/** Reads an error response into an ApiError (any body, even not JSON). */
export async function toApiError(res: Response): Promise<ApiError> {
  try {
    const body = await res.json();
    const e = body?.error ?? {};
    return new ApiError(res.status, e.code ?? "error", e.message ?? res.statusText, e.field ?? null);
  } catch {
    return new ApiError(res.status, "error", res.statusText || `HTTP ${res.status}`, null);
  }
}

export const base = "/api/v1";

export async function request<T>(method: string, path: string, body?: unknown, fetcher: typeof fetch = fetch): Promise<T> {
  const init: RequestInit = { method, headers: {} };
  if (body !== undefined) {
    init.body = JSON.stringify(body);
    (init.headers as Record<string, string>)["Content-Type"] = "application/json";
  }
  const res = await fetcher(base + path, init);
  if (!res.ok) throw await toApiError(res);
  if (res.status === 204) return undefined as T;
  return (await res.json()) as T;
}

export const api = {
  robots: () => request<Robot[]>("GET", "/robots"),
  sessions: () => request<Session[]>("GET", "/sessions"),
  session: (id: number) => request<Session>("GET", `/sessions/${id}`),
  createSession: (body: unknown) => request<Session>("POST", "/sessions", body),
  trials: (id: number) => request<Trial[]>("GET", `/sessions/${id}/trials`),
  startTrial: (id: number, body: unknown = {}) => request<Trial>("POST", `/sessions/${id}/trials`, body),
  stopTrial: (id: number, n: number) => request<Trial>("POST", `/sessions/${id}/trials/${n}/stop`, {}),
  profile: (id: number, n: number) => request<Profile>("GET", `/sessions/${id}/profiles/${n}`),
  samples: (id: number, n: number) => request<Samples>("GET", `/sessions/${id}/trials/${n}/samples`),
  accept: (id: number, body: { name?: string; comment?: string } = {}) => request<Accepted>("POST", `/sessions/${id}/accept`, body),
  reset: (id: number) => request<Session>("POST", `/sessions/${id}/reset`, {}),
  accepted: (id: number) => request<Accepted[]>("GET", `/sessions/${id}/accepted-paths`),
  addObstacle: (id: number, o: Omit<Obstacle, "id">) => request<Obstacle>("POST", `/sessions/${id}/obstacles`, o),
  moveObstacle: (id: number, oid: number, shape: Partial<Shape>) => request<Obstacle>("PATCH", `/sessions/${id}/obstacles/${oid}`, { shape }),
  deleteObstacle: (id: number, oid: number) => request<void>("DELETE", `/sessions/${id}/obstacles/${oid}`),
  urdfs: () => request<UrdfEntry[]>("GET", "/urdfs"),
  sweeps: (id: number) => request<SweepOut[]>("GET", `/sessions/${id}/sweeps`),
  sweep: (id: number, sid: number) => request<SweepOut>("GET", `/sessions/${id}/sweeps/${sid}`),
  startSweep: (id: number, body: unknown) => request<SweepOut>("POST", `/sessions/${id}/sweeps`, body),
  patchSession: (id: number, body: unknown) => request<Session>("PATCH", `/sessions/${id}`, body),
};
