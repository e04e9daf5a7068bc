// The session's live stream, reconnecting by itself.

import type { Sample, Trial } from "./api";

/** One sample: the document's `Sample` schema. */
export type LiveSample = Sample;
/**
 * A server message. By hand: the document describes the WebSocket's
 * messages in words only (`GET /sessions/{id}/live`); their parts are its
 * schemas (`Sample`, `TrialOut`).
 */
export type LiveMessage =
  | { type: "trial_started"; trial: number }
  | { type: "samples"; trial: number; sent_unix_ms: number; samples: LiveSample[] }
  | { type: "trial_ended"; trial: Trial }
  | { type: "accepted"; version: number }
  | { type: "changed"; kind: string; event: number }
  | { type: "robot"; robot_id: number; session_id: number; trial: number; running: boolean }
  | { type: "lagged"; dropped: number; trial: number; after_t_s: number | null; before_t_s: number; missed_samples: number | null; samples_url: string }
  | { type: "error"; error: { code: string; message: string; field?: string | null } };

/** The delay before reconnect attempt `n` (ms): doubling, at most 5 s. */
export function backoff(n: number): number {
  return Math.min(250 * 2 ** n, 5000);
}

export class LiveClient {
  private ws: WebSocket | null = null;
  private attempts = 0;
  private closed = false;
  private lastPush = 0;

  constructor(
    private path: string,
    private onMessage: (m: LiveMessage) => void,
    private onLink: (up: boolean) => void,
  ) {
    this.open();
  }

  private open(): void {
    const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}${this.path}`;
    const ws = new WebSocket(url);
    this.ws = ws;
    ws.onopen = () => {
      this.attempts = 0;
      this.onLink(true);
    };
    ws.onmessage = (e) => this.onMessage(JSON.parse(e.data) as LiveMessage);
    ws.onclose = () => {
      if (this.closed) return;
      this.onLink(false);
      setTimeout(() => this.open(), backoff(this.attempts++));
    };
  }

  /** Pushes the simulated robot (N per axis, held 250 ms by the server), at most 100 times a second; `now` sends it even sooner (a release). */
  push(force: number[], now = false): void {
    const t = performance.now();
    if ((!now && t - this.lastPush < 10) || this.ws?.readyState !== WebSocket.OPEN) return;
    this.lastPush = t;
    this.ws.send(JSON.stringify({ type: "push", force_n: force }));
  }

  close(): void {
    this.closed = true;
    this.ws?.close();
  }
}
