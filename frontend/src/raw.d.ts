// A file's text, as Vite imports it with `?raw` (the tests read the page's forms).
declare module "*?raw" {
  const text: string;
  export default text;
}
