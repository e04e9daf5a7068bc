// The operator's page: wires the panels together and starts it.
//
//   state.ts        the page's state, the status line, the session's path
//   charts.ts       the force against t and s, the bars
//   workspace.ts    the canvas: drawing, obstacles by mouse, pan/zoom, the hand push
//   obstacles.ts    obstacles by numbers, the obstacle list
//   lab.ts          the tuning lab: sweeps, the heat map, λ applied
//   params.ts       the session's parameters, edited between trials
//   sessions.ts     sessions, trials live, history/replay, accept/reset/export
//   form.ts         the new-session form
//   frame.ts        the frame loop and its benchmark (`?bench`)
//   library.ts      the library and the audit pages (?view=library, ?view=audit)
//   login.ts        the login dialog (a name and password, or the server's token), who is logged in
//   keys.ts         the keyboard shortcuts and their help overlay
//
// Each imports only the ones above it in this list (and the pure logic:
// api, geometry, buffer, bars, heatmap, live, requests, roles); the panels above
// sessions.ts that must reload the session get `loadSession` handed in here.

import "./style.css";
import { initCharts, resizeBars } from "./charts";
import { initForm } from "./form";
import { frameBench, startFrames } from "./frame";
import { whenUnauthorized } from "./api";
import { initKeys } from "./keys";
import { initLab, resizeLab } from "./lab";
import { initTuner, resizeTuner } from "./tuner";
import { currentView, initViews } from "./library";
import { askLogin, initLogin, showWho } from "./login";
import { initObstacleDialog } from "./obstacles";
import { initParams } from "./params";
import { initSessions, loadArms, loadSession, loadSessions } from "./sessions";
import { pageLabels, setLabels } from "./requests";
import { showError } from "./state";
import { initWorkspace, resizeWorkspace } from "./workspace";

// The words for each field are the page's own labels.
setLabels(pageLabels(document));
whenUnauthorized(askLogin);
initLogin();
initCharts();
initWorkspace(loadSession);
initObstacleDialog(loadSession);
initLab(loadSession);
initTuner(loadSession);
initParams(loadSession);
initSessions();
initForm();
initKeys();

function resize(): void {
  resizeBars();
  resizeLab();
  resizeTuner();
  resizeWorkspace();
}
window.addEventListener("resize", resize);
resize();
startFrames();

(window as unknown as { silcFrameBench: typeof frameBench }).silcFrameBench = frameBench;
if (!new URLSearchParams(location.search).has("bench")) {
  // Who is there first (a login, if the server asks): the page shows what
  // their role may do.
  showWho()
    .catch(showError)
    .finally(() => {
      // The library's and the audit's pages read their own lists; the
      // export settings (the arms) serve the library's exports too.
      if (currentView() === "session") loadSessions().catch(showError);
      else initViews();
      loadArms().catch(showError);
    });
}
