// The session's live stream, reconnecting by itself.

import type { Sample, Schemas } from "./api";

/** One sample: the document's `Sample` schema. */
export type LiveSample = Sample;
/** A server message: the document's `LiveMessage` schema (one object per `type`). */
export type LiveMessage = Schemas["LiveMessage"];
/** A client message: the document's `LiveClientMessage` schema. */
export type LiveClientMessage = Schemas["LiveClientMessage"];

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
    const push: LiveClientMessage = { type: "push", force_n: force };
    this.ws.send(JSON.stringify(push));
  }

  close(): void {
    this.closed = true;
    this.ws?.close();
  }
}
