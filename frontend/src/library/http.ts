// Multipart uploads and zip downloads for the library (api.ts speaks JSON only); errors
// become the same ApiError as api() gives: {"error": {code, message, path}}.
import { ApiError, detailMessage } from "../api";

const token = new URLSearchParams(window.location.search).get("token");

function headers(): Record<string, string> {
  return token ? { "X-Itasc-Token": token } : {};
}

async function failure(response: Response, what: string): Promise<ApiError> {
  const text = await response.text();
  try {
    const data = JSON.parse(text) as { error?: { message: string; code: string; path?: string }; detail?: { loc: (string | number)[]; msg: string }[] };
    if (data.error) return new ApiError(data.error.message, response.status, data.error.code, data.error.path ?? "");
    if (Array.isArray(data.detail) && data.detail.length) return new ApiError(detailMessage(data.detail), response.status, "invalid", data.detail[0].loc.join("."));
  } catch { /* not JSON */ }
  return new ApiError(`${what} was refused (HTTP ${response.status})`, response.status, "http", "");
}

/** POST a multipart form (the package zip as `file`, repeatable fields as arrays). */
export async function postForm<T>(path: string, file: Blob, filename: string, fields: Record<string, string | string[] | boolean> = {}): Promise<T> {
  const form = new FormData();
  form.append("file", file, filename);
  for (const [key, value] of Object.entries(fields)) {
    for (const v of Array.isArray(value) ? value : [value]) form.append(key, String(v));
  }
  let response: Response;
  try { response = await fetch(path, { method: "POST", headers: headers(), body: form }); }
  catch { throw new ApiError("the studio's server does not answer", 0, "network", ""); }
  if (!response.ok) throw await failure(response, "the upload");
  return (await response.json()) as T;
}

/** GET a zip: its bytes and the file name the server gives (Content-Disposition). */
export async function getZip(path: string, fallback: string): Promise<{ blob: Blob; filename: string }> {
  let response: Response;
  try { response = await fetch(path, { headers: headers() }); }
  catch { throw new ApiError("the studio's server does not answer", 0, "network", ""); }
  if (!response.ok) throw await failure(response, "the download");
  const match = /filename="([^"]+)"/.exec(response.headers.get("Content-Disposition") ?? "");
  return { blob: await response.blob(), filename: match ? match[1] : fallback };
}

/** Hand a blob to the browser as a download named `filename`. */
export function saveBlob(blob: Blob, filename: string): void {
  const url = URL.createObjectURL(blob);
  const link = document.createElement("a");
  link.href = url; link.download = filename; link.style.display = "none";
  document.body.appendChild(link); link.click(); link.remove();
  window.setTimeout(() => URL.revokeObjectURL(url), 10_000);
}
