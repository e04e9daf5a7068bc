// Obstacles the keyboard's way: added by numbers in a dialog, listed under
// the workspace with a delete button each.

import { api, type Obstacle } from "./api";
import { $, errorText, state } from "./state";
import { deleteObstacle, type Reload } from "./workspace";

/** The obstacles as a list with delete buttons. */
export function renderObstacleList(obstacles: Obstacle[]): void {
  const olist = $("obstacle-list");
  olist.innerHTML = "";
  for (const o of obstacles) {
    const li = document.createElement("li");
    const c = o.shape.center_m;
    li.textContent = `${o.shape.kind} at (${c[0].toFixed(3)}, ${c[1].toFixed(3)}) m, pass ${o.pass} `;
    const del = document.createElement("button");
    del.type = "button";
    del.textContent = "delete";
    del.dataset.needs = "engineer";
    del.setAttribute("aria-label", `delete the ${o.shape.kind} at ${c[0].toFixed(2)}, ${c[1].toFixed(2)}`);
    // An archived session is kept as it is; obstacles change between trials.
    const archived = state.session?.status !== "active";
    del.disabled = archived || state.running !== null;
    del.title = archived ? "The session is archived: make it active again first" : state.running !== null ? "Between trials only" : "";
    del.addEventListener("click", () => deleteObstacle(o.id));
    li.append(del);
    olist.append(li);
  }
}

/** Wires "Add by numbers…" and its dialog. */
export function initObstacleDialog(reload: Reload): void {
  const obstacleDialog = $<HTMLDialogElement>("obstacle-dialog");
  const obstacleForm = $<HTMLFormElement>("obstacle-form");
  $("add-obstacle").addEventListener("click", () => {
    (obstacleForm.querySelector(".error") as HTMLElement).textContent = "";
    obstacleDialog.showModal();
  });
  $("obstacle-cancel").addEventListener("click", () => obstacleDialog.close());
  obstacleForm.addEventListener("submit", async (e) => {
    e.preventDefault();
    const s = state.session;
    if (!s) return;
    const v = (n: string) => (obstacleForm.elements.namedItem(n) as HTMLInputElement).value;
    const num = (n: string) => Number(v(n));
    const kind = v("kind") as "rectangle" | "circle";
    const shape = kind === "circle"
      ? { kind, center_m: [num("cx"), num("cy")] as [number, number], radius_m: num("r") }
      : { kind, center_m: [num("cx"), num("cy")] as [number, number], size_m: [num("w"), num("h")] as [number, number] };
    try {
      await api.addObstacle(s.id, { shape, pass: v("pass") as Obstacle["pass"] });
      obstacleDialog.close();
      await reload(s.id);
    } catch (err) {
      (obstacleForm.querySelector(".error") as HTMLElement).textContent = errorText(err);
    }
  });
}
