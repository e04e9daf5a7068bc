// The page's forms as the tests see them: the `data-field` of each input
// (index.html), what `formFields` reads from them in the browser.

import html from "../index.html?raw";
import { setLabels, type Fields, type Labels } from "./requests";

/** The inputs of the form `id` of the page and the request fields they set. */
export function fieldsOf(id: string): Fields {
  const start = html.indexOf(`id="${id}"`);
  if (start < 0) throw new Error(`index.html has no form ${id}`);
  const form = html.slice(start, html.indexOf("</form>", start));
  const out: Fields = {};
  for (const m of form.matchAll(/<input name="(\w+)" data-field="([^"]+)"/g)) out[m[1]] = m[2];
  return out;
}

/** The new-session form's fields. */
export const SESSION_FORM = fieldsOf("session-form");
/** The session-parameters form's fields. */
export const PARAMS_FORM = fieldsOf("params-form");

/** The page's labels as `pageLabels` reads them in the browser: each `<label>`'s text before its control. */
export function labelsOf(page: string): Labels {
  const out: Labels = { byField: {}, byName: {} };
  for (const m of page.matchAll(/<label[^>]*>([^<]*)<(?:input|select) name="(\w+)"(?: data-field="([^"]+)")?/g)) {
    const text = m[1].replace(/\s+/g, " ").trim();
    if (text === "") continue;
    out.byName[m[2]] ??= text;
    if (m[3]) out.byField[m[3]] = text;
  }
  return out;
}

// The tests read the page's words, as the page does.
setLabels(labelsOf(html));
