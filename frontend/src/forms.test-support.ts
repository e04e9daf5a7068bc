// The page's forms as the tests see them: the `data-field` of each input
// (index.html), what `formFields` reads from them in the browser.

import html from "../index.html?raw";
import type { Fields } from "./requests";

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
