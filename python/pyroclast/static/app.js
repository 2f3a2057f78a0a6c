// The page of `pyroclast serve`: controls made from the scene-key table, the progressive render,
// the camera by mouse. Every edit goes to the server, which edits the scene file's document.
const token = document.querySelector('meta[name=token]').content;
const keys = await (await fetch(`keys?token=${encodeURIComponent(token)}`)).json();
const ws = new WebSocket(`ws://${location.host}/ws?token=${encodeURIComponent(token)}`);
const $ = (id) => document.getElementById(id);

const TABLES = ['', 'image', 'camera', 'march', 'sky', 'animation'];
const ENTRIES = ['light', 'puff', 'points', 'volume'];
const ADDABLE = ['puff', 'light'];

let state = null;          // the server's last state
let structure = '';        // what the panel was built for
let latest = 0;            // newest render generation shown
let sentAt = null;         // when the last edit was sent, for the latency figures
let awaiting = 0;          // the render generation of the last edit
let firstLatency = null;
const controls = new Map(); // path -> {key, update(value, isSet, keyed)}

function send(op, fields = {}) {
  if (op === 'set' || op === 'undo' || op === 'redo' || op === 'add' || op === 'delete' || op === 'duplicate' || op === 'frame') {
    sentAt = performance.now();
    firstLatency = null;
  }
  ws.send(JSON.stringify({ op, ...fields }));
}

// Edits sent at most once an animation frame: the latest value of each path wins.
const pending = new Map();
let flushing = false;
function setKey(path, value) {
  pending.set(path, value);
  if (!flushing) {
    flushing = true;
    requestAnimationFrame(() => {
      flushing = false;
      send('set', { changes: [...pending.entries()] });
      pending.clear();
    });
  }
}

// The keys of a table that the scene's format has (raising `format` shows the newer ones).
function keysOf(table, entry, format) {
  let list = table === 'points'
    ? keys.filter((k) => k.table === 'points' || (k.table === 'puff' && k.in_points))
    : keys.filter((k) => k.table === table);
  list = list.filter((k) => k.format <= format);
  if (table === 'light')
    list = list.filter((k) => k.light_types.includes(entry?.type ?? 'point'));
  return list;
}

function hint(k) {
  return `${k.doc}\n${k.type}; default ${k.default}` + (k.format > 1 ? `; scene format ${k.format}` : '') +
    (k.keyframes ? '; takes keyframes' : '');
}

// A slider's span for a number: its range where finite, else about the value.
function span(k, v) {
  let [lo, hi] = k.range;
  const m = Math.max(Math.abs(v), 1);
  if (!Number.isFinite(lo) && !Number.isFinite(hi)) { lo = v - 4 * m; hi = v + 4 * m; }
  else if (!Number.isFinite(hi)) hi = Math.max(lo + 1, 4 * m, v * 2);
  else if (!Number.isFinite(lo)) lo = Math.min(hi - 1, -4 * m);
  return [lo, hi];
}

function numberInput(value, step, onChange) {
  const n = document.createElement('input');
  n.type = 'number';
  n.step = step;
  n.value = value;
  n.addEventListener('change', () => { if (n.value !== '') onChange(Number(n.value)); });
  return n;
}

// One key's row: its control by kind, a reset button where the file sets it.
function keyRow(path, k) {
  const row = document.createElement('div');
  row.className = 'key';
  row.title = hint(k);
  row.dataset.path = path;
  const label = document.createElement('label');
  label.textContent = k.name;
  const box = document.createElement('div');
  box.className = 'control';
  const reset = document.createElement('button');
  reset.className = 'reset';
  reset.textContent = '↺';
  reset.title = 'Remove from the file: back to the default';
  reset.onclick = () => setKey(path, null);
  row.append(label, box, reset);

  let update;
  const kind = k.kind;
  const wide = kind === 'integer' && !(k.range[1] - k.range[0] <= 1e5);
  if (kind === 'integer' && wide) {
    const n = numberInput(0, 1, (v) => setKey(path, Math.round(v)));
    box.append(n);
    update = (v) => { if (document.activeElement !== n) n.value = v; };
  } else if (kind === 'number' || kind === 'integer') {
    const r = document.createElement('input');
    r.type = 'range';
    const n = numberInput(0, kind === 'integer' ? 1 : 'any', (v) => setKey(path, kind === 'integer' ? Math.round(v) : v));
    r.addEventListener('input', () => {
      const v = kind === 'integer' ? Math.round(Number(r.value)) : Number(r.value);
      n.value = v;
      setKey(path, v);
    });
    box.append(r, n);
    // The slider's span is fixed while it is in use: a span that followed the value would move
    // the thumb under the pointer and run away.
    update = (v) => {
      if (document.activeElement !== r) {
        const [lo, hi] = span(k, v);
        r.min = lo; r.max = hi; r.step = kind === 'integer' ? 1 : (hi - lo) / 400;
        r.value = v;
      }
      if (document.activeElement !== n) n.value = +v.toPrecision(6);
    };
  } else if (kind === 'vec3' || kind === 'color' || kind === 'temperature' || kind === 'color_or_grid') {
    const count = kind === 'temperature' ? 2 : 3;
    const inputs = [];
    for (let i = 0; i < count; i++) {
      const n = numberInput(0, kind === 'temperature' ? 50 : 0.05, () => setKey(path, inputs.map((x) => Number(x.value))));
      inputs.push(n);
      box.append(n);
    }
    update = (v) => {
      const values = Array.isArray(v) ? v : [];
      inputs.forEach((n, i) => { if (document.activeElement !== n) n.value = values[i] ?? ''; });
    };
  } else if (kind === 'choice') {
    const s = document.createElement('select');
    for (const c of k.choices) s.add(new Option(c, c));
    s.onchange = () => setKey(path, s.value);
    box.append(s);
    update = (v) => { s.value = v; };
  } else if (kind === 'boolean') {
    const c = document.createElement('input');
    c.type = 'checkbox';
    c.onchange = () => setKey(path, c.checked);
    box.append(c);
    update = (v) => { c.checked = v; };
  } else {
    const t = document.createElement('input');
    t.type = 'text';
    t.onchange = () => setKey(path, t.value);
    box.append(t);
    update = (v) => { if (document.activeElement !== t) t.value = v ?? ''; };
    if (path === 'image.display' || path === 'image.view') {
      // The config's displays, or the chosen display's views, as suggestions (defaults first).
      const list = document.createElement('datalist');
      list.id = `choices-${path}`;
      t.setAttribute('list', list.id);
      box.append(list);
      const text = update;
      update = (v) => {
        text(v);
        const displays = state?.displays ?? {};
        const display = state?.values?.image?.display || Object.keys(displays)[0];
        const names = path === 'image.display' ? Object.keys(displays) : (displays[display] ?? []);
        list.replaceChildren(...names.map((n) => new Option(n, n)));
        t.placeholder = names[0] ? `${names[0]} (default)` : 'needs an OpenColorIO config';
      };
    }
  }
  const keyed = document.createElement('span');
  keyed.className = 'keyed';
  keyed.textContent = 'keyframed in the file';
  return {
    row, key: k,
    update(value, isSet, isKeyed) {
      row.classList.toggle('set', isSet);
      if (isKeyed) { box.replaceChildren(keyed); return; }
      // An unset string (a default view) is left out of the resolved scene: shown empty.
      if (value !== undefined || k.kind === 'string') update(value);
    },
  };
}

function section(title, buttons) {
  const d = document.createElement('details');
  d.open = true;
  const s = document.createElement('summary');
  s.textContent = title;
  for (const [text, action] of buttons) {
    const b = document.createElement('button');
    b.textContent = text;
    b.onclick = (e) => { e.preventDefault(); action(); };
    s.append(b);
  }
  d.append(s);
  return d;
}

function shape(v) {
  const parts = [];
  for (const t of ENTRIES) {
    const list = v?.[t] ?? [];
    parts.push(t + ':' + list.map((e) => e.type ?? '').join(','));
  }
  return parts.join('|') + '|' + v?.format;
}

function buildPanel(v) {
  const panel = $('panel');
  const open = new Set([...panel.querySelectorAll('details')].filter((d) => !d.open).map((d) => d.dataset.title));
  panel.replaceChildren();
  controls.clear();
  const add = (details, table, index, entry) => {
    for (const k of keysOf(table, entry, v.format)) {
      const path = table === '' ? k.name : index ? `${table}.${index}.${k.name}` : `${table}.${k.name}`;
      const c = keyRow(path, k);
      controls.set(path, c);
      details.append(c.row);
    }
  };
  for (const t of TABLES) {
    if (!keysOf(t, null, v.format).length) continue;
    const title = t === '' ? 'scene' : `[${t}]`;
    const d = section(title, []);
    d.dataset.title = title;
    add(d, t, null, null);
    panel.append(d);
  }
  for (const t of ENTRIES) {
    const list = v?.[t] ?? [];
    list.forEach((entry, i) => {
      const title = `[[${t}]] ${i + 1}` + (t === 'light' ? ` (${entry.type ?? 'point'})` : '');
      const buttons = [['Delete', () => send('delete', { table: t, index: i + 1 })]];
      if (ADDABLE.includes(t)) buttons.unshift(['Duplicate', () => send('duplicate', { table: t, index: i + 1 })]);
      const d = section(title, buttons);
      d.dataset.title = title;
      add(d, t, i + 1, entry);
      panel.append(d);
    });
  }
  for (const t of ADDABLE) {
    const b = document.createElement('button');
    b.className = 'add';
    b.textContent = `Add ${t}`;
    b.onclick = () => send('add', { table: t });
    panel.append(b);
  }
  for (const d of panel.querySelectorAll('details')) if (open.has(d.dataset.title)) d.open = false;
}

function refreshPanel() {
  const v = state.values;
  if (!v) return;
  if (shape(v) !== structure) {
    structure = shape(v);
    buildPanel(v);
  }
  for (const [path, c] of controls) {
    const parts = path.split('.');
    let value, setIn;
    if (parts.length === 1) { value = v[parts[0]]; setIn = state.set['']; }
    else if (parts.length === 2) { value = v[parts[0]]?.[parts[1]]; setIn = state.set[parts[0]]; }
    else {
      const entry = v[parts[0]][Number(parts[1]) - 1];
      value = entry?.[parts[2]];
      setIn = state.set[parts[0]]?.[Number(parts[1]) - 1];
    }
    const name = parts[parts.length - 1];
    if (value !== null && typeof value === 'object' && !Array.isArray(value)) value = undefined; // keyframes
    c.update(value, !!setIn && name in setIn, !!setIn && setIn[name] === true);
  }
}

function showMessages(errors, warnings) {
  const list = $('messages');
  list.replaceChildren();
  for (const e of errors) {
    const li = document.createElement('li');
    li.className = 'error';
    li.textContent = e;
    list.append(li);
  }
  for (const w of warnings) {
    const li = document.createElement('li');
    li.className = 'warning';
    li.textContent = w;
    list.append(li);
  }
}

function toolbar() {
  $('undo').disabled = !state.undo;
  $('redo').disabled = !state.redo;
  $('save').disabled = !state.dirty;
  $('status').textContent = state.dirty ? 'unsaved changes' : 'saved';
  const [start, end] = state.frames ?? [1, 1];
  $('timeline').hidden = !(end > start);
  const slider = $('frameSlider');
  slider.min = start;
  slider.max = end;
  const frame = state.frame ?? start;
  if (document.activeElement !== slider) slider.value = frame;
  $('frameLabel').textContent = `frame ${frame} of ${start}–${end}`;
}

const si = (x) => x >= 1e9 ? (x / 1e9).toFixed(1) + ' G' : x >= 1e6 ? (x / 1e6).toFixed(1) + ' M' : x >= 1e3 ? (x / 1e3).toFixed(1) + ' k' : String(x);

ws.onmessage = (event) => {
  const m = JSON.parse(event.data);
  if (m.type === 'state') {
    state = m;
    if (m.generation) awaiting = m.generation;
    toolbar();
    refreshPanel();
    defaultOutput();
    showMessages(m.error ? [m.error] : [], []);
  } else if (m.type === 'image') {
    if (m.generation < latest) return;
    latest = m.generation;
    const img = $('render');
    img.src = 'data:image/png;base64,' + m.png;
    const full = state?.values?.image;
    if (full) img.style.setProperty('--image-width', full.width + 'px');
    // From the change to the first and to the last pass of its render.
    if (sentAt !== null && m.generation >= awaiting) {
      const ms = performance.now() - sentAt;
      if (firstLatency === null) firstLatency = ms;
      $('numbers').dataset.firstMs = firstLatency.toFixed(1);
      if (m.pass === m.passes) $('numbers').dataset.fullMs = ms.toFixed(1);
    }
    $('numbers').textContent = `pass ${m.pass}/${m.passes} · ${m.width}×${m.height} · ${(m.seconds * 1000).toFixed(0)} ms · ` +
      `${si(m.camera_samples)} camera + ${si(m.shadow_samples)} shadow samples · caches ${si(m.cache_bytes)}B` +
      (firstLatency !== null ? ` · first image ${firstLatency.toFixed(0)} ms after the change` : '');
    $('numbers').dataset.pass = `${m.pass}/${m.passes}`;
    $('numbers').dataset.done = m.pass === m.passes;
    $('numbers').dataset.generation = m.generation;
    showMessages([], m.warnings);
  } else if (m.type === 'error') {
    showMessages([m.message], []);
  } else if (m.type === 'file') {
    showFileRender(m);
  } else if (m.type === 'overlay') {
    $('layout').src = 'data:image/png;base64,' + m.png;
    $('layout').hidden = !$('overlay').checked;
  }
};
// "Render to file": the command line's render or flipbook of the scene as it stands here.
function showFileRender(m) {
  const status = $('fileStatus');
  const running = m.state === 'running';
  $('fileStart').disabled = running;
  $('fileCancel').disabled = !running;
  $('fileProgress').hidden = !running;
  status.className = m.state === 'refused' ? 'failed' : m.state;
  status.dataset.state = m.state;
  const command = document.createElement('code');
  command.textContent = m.command ?? '';
  if (running) {
    $('fileProgress').value = (m.index + m.fraction) / Math.max(1, m.count);
    status.replaceChildren(`frame ${m.frame} (${m.index + 1}/${m.count}) ${(100 * m.fraction).toFixed(0)}% · as `, command);
  } else if (m.state === 'cancelled') {
    status.replaceChildren('cancelled: the frame under way was not written · ', command);
  } else {
    const counts = `${m.rendered ?? 0} rendered, ${m.skipped ?? 0} skipped, ${m.failed ?? 0} failed in ${(m.seconds ?? 0).toFixed(1)} s`;
    const outputs = (m.outputs ?? []).slice(0, 4).join(', ') + ((m.outputs ?? []).length > 4 ? ', …' : '');
    const errors = (m.errors ?? []).join('; ');
    if (m.state === 'refused') status.replaceChildren(`refused: ${errors}`);
    else status.replaceChildren(`${m.state === 'done' ? 'done' : 'failed'}: ${counts}${outputs ? ' → ' + outputs : ''}` +
      `${errors ? ' · ' + errors : ''} · as `, command);
    status.dataset.outputs = JSON.stringify(m.outputs ?? []);
  }
}

function defaultOutput() {
  if ($('fileOutput').value || !state) return;
  const stem = state.file.replace(/\.toml$/, '');
  const [start, end] = state.frames ?? [1, 1];
  $('fileOutput').placeholder = end > start ? `${stem}.####.exr` : `${stem}.exr`;
  $('fileFrames').placeholder = end > start ? `${start}-${end}` : 'frames, as 1-24';
}

$('fileRender').onsubmit = (e) => {
  e.preventDefault();
  const kind = $('fileKind').value;
  const output = $('fileOutput').value || $('fileOutput').placeholder.replace('.####.exr', kind === 'flipbook' ? '_sheet.png' : '.####.exr');
  const [start, end] = state?.frames ?? [1, 1];
  const frames = $('fileFrames').value || (end > start ? `${start}-${end}` : '');
  $('fileStatus').className = '';
  $('fileStatus').textContent = 'starting…';
  send('render_file', { kind, output, frames, alpha: $('fileAlpha').checked, skip_existing: $('fileSkip').checked });
};
$('fileCancel').onclick = () => send('cancel_file');

ws.onclose = () => { $('status').textContent = 'disconnected from pyroclast serve'; };

$('undo').onclick = () => send('undo');
$('redo').onclick = () => send('redo');
$('save').onclick = () => send('save');
$('overlay').onchange = () => {
  if ($('overlay').checked) send('overlay');
  else $('layout').hidden = true;
};
document.addEventListener('keydown', (e) => {
  if (!(e.ctrlKey || e.metaKey)) return;
  if (e.key === 's') { e.preventDefault(); send('save'); }
  else if (e.key.toLowerCase() === 'z') { e.preventDefault(); send(e.shiftKey ? 'redo' : 'undo'); }
});

// The frame slider and play.
let playing = null;
$('frameSlider').oninput = () => send('frame', { frame: Number($('frameSlider').value) });
$('play').onclick = () => {
  if (playing) { clearInterval(playing); playing = null; $('play').textContent = 'Play'; return; }
  $('play').textContent = 'Stop';
  playing = setInterval(() => {
    const [start, end] = state.frames;
    const next = (state.frame ?? start) >= end ? start : (state.frame ?? start) + 1;
    state.frame = next;
    $('frameSlider').value = next;
    send('frame', { frame: next });
  }, 1000 / (state.fps || 24));
};

// The camera by mouse: orbit about look_at, pan, dolly.
const sub = (a, b) => a.map((x, i) => x - b[i]);
const add = (a, b) => a.map((x, i) => x + b[i]);
const scale = (a, s) => a.map((x) => x * s);
const dot = (a, b) => a.reduce((s, x, i) => s + x * b[i], 0);
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => scale(a, 1 / Math.hypot(...a));
const round = (a) => a.map((x) => Math.round(x * 1e4) / 1e4);
// Rotates v about the unit axis k by angle t (Rodrigues).
const rotate = (v, k, t) => add(add(scale(v, Math.cos(t)), scale(cross(k, v), Math.sin(t))), scale(k, dot(k, v) * (1 - Math.cos(t))));

// While a drag lasts it moves its own copy of the camera: the server's states lag behind it.
function camera() {
  if (drag?.camera) return drag.camera;
  const c = state.values.camera;
  return { position: c.position, look_at: c.look_at, up: norm(c.up) };
}
function moveCamera(position, look_at) {
  const c = { position: round(position), look_at: round(look_at), up: camera().up };
  if (drag) drag.camera = c;
  setKey('camera.position', c.position);
  setKey('camera.look_at', c.look_at);
}
let drag = null;
const frameEl = $('frame');
frameEl.addEventListener('contextmenu', (e) => e.preventDefault());
frameEl.addEventListener('pointerdown', (e) => {
  if (!state?.values) return;
  drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 };
  drag.camera = camera();
  frameEl.setPointerCapture(e.pointerId);
});
frameEl.addEventListener('pointermove', (e) => {
  if (!drag) return;
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  drag.x = e.clientX;
  drag.y = e.clientY;
  const { position, look_at, up } = camera();
  const offset = sub(position, look_at);
  const forward = norm(scale(offset, -1));
  const right = norm(cross(forward, up));
  if (drag.pan) {
    const d = Math.hypot(...offset) * 0.002;
    const move = add(scale(right, -dx * d), scale(cross(right, forward), dy * d));
    moveCamera(add(position, move), add(look_at, move));
  } else {
    let o = rotate(offset, up, -dx * 0.008);
    const pitched = rotate(o, right, -dy * 0.008);
    if (Math.abs(dot(norm(pitched), up)) < 0.98) o = pitched; // not over the pole
    moveCamera(add(look_at, o), look_at);
  }
});
frameEl.addEventListener('pointerup', () => { drag = null; });
frameEl.addEventListener('wheel', (e) => {
  if (!state?.values) return;
  e.preventDefault();
  const { position, look_at } = camera();
  moveCamera(add(look_at, scale(sub(position, look_at), Math.exp(e.deltaY * 0.001))), look_at);
}, { passive: false });
