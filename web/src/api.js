// Calls to the dashboard's JSON API and WebSocket, plus the number/time formatting the pages share.
// Every call is same-origin, so the access token cookie (if the server uses one) goes along.

/** An API error: the HTTP status and the server's {"error", "field"} body. */
export class ApiError extends Error {
  constructor(status, message, field) {
    super(message);
    this.status = status;
    this.field = field ?? null;
  }
}

/** Sends a request to the API and returns its JSON (null for 204); throws ApiError on 4xx/5xx. */
export async function api(method, path, body) {
  const init = { method, credentials: 'same-origin', headers: {} };
  if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(path, init);
  } catch (e) {
    throw new ApiError(0, `server unreachable (${e.message})`, null);
  }
  if (response.status === 204) return null;
  const text = await response.text();
  let data = null;
  try {
    data = text ? JSON.parse(text) : null;
  } catch {
    data = null;
  }
  if (!response.ok) {
    const message = data?.error ?? (text || response.statusText || `HTTP ${response.status}`);
    throw new ApiError(response.status, message, data?.field);
  }
  return data;
}

/**
 * Opens the study's event WebSocket and keeps it open (reconnecting after a drop) until
 * `close()` is called. `onEvent` receives each parsed message; `onStatus` receives
 * 'open' | 'closed' | 'reconnecting'. `onOpen` runs on every (re)connection, so the caller can
 * refetch what it may have missed while disconnected.
 */
export function studyEvents(studyId, { onEvent, onStatus = () => {}, onOpen = () => {} }) {
  const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
  const url = `${scheme}://${location.host}/api/studies/${studyId}/events`;
  let socket = null;
  let closed = false;
  let retryMs = 500;
  let opened;
  const firstOpen = new Promise((resolve) => { opened = resolve; });

  function connect() {
    socket = new WebSocket(url);
    socket.addEventListener('open', () => {
      retryMs = 500;
      onStatus('open');
      opened();
      onOpen();
    });
    socket.addEventListener('message', (m) => {
      let event;
      try {
        event = JSON.parse(m.data);
      } catch {
        return;
      }
      onEvent(event);
    });
    socket.addEventListener('close', () => {
      if (closed) return;
      onStatus('reconnecting');
      // Resolve anyway so a page whose socket never opens still loads its data.
      opened();
      setTimeout(connect, retryMs);
      retryMs = Math.min(retryMs * 2, 10000);
    });
  }
  connect();
  return {
    /** Resolves once the first connection attempt has opened (or failed). */
    ready: firstOpen,
    close() {
      closed = true;
      socket?.close();
      onStatus('closed');
    },
  };
}

/** A number in engineering-friendly form (4 significant digits, exponent when tiny/huge). */
export function fmtNum(x, digits = 4) {
  if (x === null || x === undefined || Number.isNaN(x)) return '–';
  if (x === 0) return '0';
  const a = Math.abs(x);
  if (a >= 1e5 || a < 1e-3) return x.toExponential(digits - 1);
  return Number(x.toPrecision(digits)).toString();
}

/** Seconds as "1 h 02 min", "3 min 20 s" or "12 s". */
export function fmtDuration(s) {
  if (s === null || s === undefined || !Number.isFinite(s)) return '–';
  s = Math.max(0, Math.round(s));
  const h = Math.floor(s / 3600);
  const m = Math.floor((s % 3600) / 60);
  const sec = s % 60;
  if (h > 0) return `${h} h ${String(m).padStart(2, '0')} min`;
  if (m > 0) return `${m} min ${String(sec).padStart(2, '0')} s`;
  return `${sec} s`;
}

/** A stored timestamp as local date and time (falls back to the raw text). */
export function fmtTime(t) {
  if (!t) return '–';
  // SQLite's "YYYY-MM-DD HH:MM:SS" is UTC; make it ISO so Date parses it as such.
  const iso = /^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d/.test(t) ? `${t.replace(' ', 'T')}Z` : t;
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? t : d.toLocaleString(undefined, { dateStyle: 'short', timeStyle: 'short' });
}

/** Escapes text for insertion into HTML. */
export function esc(s) {
  return String(s ?? '').replace(/[&<>"']/g, (c) => ({
    '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;',
  })[c]);
}

/** The JSON the page template put in #app's data-page attribute. */
export function pageData() {
  return JSON.parse(document.getElementById('app').dataset.page);
}
