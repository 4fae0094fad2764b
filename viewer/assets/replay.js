// The replay page (docs/replay.md): a 3D scene of the mission at a time t,
// a timeline, details on hover and click, and the auction on the wall clock.
// Data: the JSON of viewer::Replay in #replay-data. Scenario coordinates are
// used as they are, z up. Tests drive the page through window.replay.
// With #live-config set (cbba-report live) it is the live view: the server's
// event stream brings the agents' states, liveliness and plans (window.live).

const THREE = await loadThree();
const data = JSON.parse(document.getElementById("replay-data").textContent);
const live = JSON.parse(document.getElementById("live-config")?.textContent || "null");

// three's module build imports its core by a relative path, which a blob URL
// cannot resolve: import the core first and point that import at it.
async function loadThree() {
  const text = (id) => document.getElementById(id).textContent;
  const url = (src) => URL.createObjectURL(new Blob([src], { type: "text/javascript" }));
  const spec = '"./three.core.min.js"';
  const module = text("three-module");
  if (!module.includes(spec)) throw new Error("three.module.min.js does not import " + spec);
  const core = url(text("three-core"));
  return import(url(module.replaceAll(spec, JSON.stringify(core))));
}

// ---------------------------------------------------------------- geometry

// de Casteljau on (x, y, z, t) control points.
function bezier(cp, u) {
  const p = cp.map((q) => q.slice());
  for (let r = 1; r < p.length; r++) {
    for (let i = 0; i < p.length - r; i++) {
      for (let k = 0; k < 4; k++) p[i][k] = (1 - u) * p[i][k] + u * p[i + 1][k];
    }
  }
  return p[0];
}

// An agent's committed trajectory as a function of time, as report's
// Trajectory: it waits at its start before its first curve and hovers where
// it ended after its last; within a curve t(u) is monotone, so bisection.
class Track {
  constructor(start, legs) {
    this.start = start;
    this.curves = legs.flatMap((l) => l.control_points).filter((c) => c.length > 0);
  }
  positionAt(t) {
    const cs = this.curves;
    if (cs.length === 0 || t <= cs[0][0][3]) return this.start.slice();
    const c = cs.find((c) => c[c.length - 1][3] >= t);
    if (!c) {
      const last = cs[cs.length - 1];
      return last[last.length - 1].slice(0, 3);
    }
    let lo = 0, hi = 1;
    for (let i = 0; i < 50; i++) {
      const mid = 0.5 * (lo + hi);
      if (bezier(c, mid)[3] < t) lo = mid; else hi = mid;
    }
    return bezier(c, 0.5 * (lo + hi)).slice(0, 3);
  }
  // Points along the whole path (start included) with their times.
  samples(perCurve) {
    const pts = [[...this.start, 0]];
    for (const c of this.curves) {
      // A segment (degree 1, the live view's polylines) needs its ends only.
      const n = c.length === 2 ? 2 : perCurve;
      for (let k = 0; k < n; k++) pts.push(bezier(c, k / (n - 1)));
    }
    return pts;
  }
}

// Index of the last sample at or before t (samples sorted by time).
function lastAtOrBefore(times, t) {
  let lo = 0, hi = times.length - 1;
  if (t < times[0]) return 0;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (times[mid] <= t) lo = mid; else hi = mid - 1;
  }
  return lo;
}

const boxAt = (o, t) => ({
  min: o.min.map((v, k) => v + o.velocity[k] * t),
  max: o.max.map((v, k) => v + o.velocity[k] * t),
});
const taskAt = (task, t) => task.position.map((v, k) => v + task.velocity[k] * t);

// ---------------------------------------------------------------- scene

const sceneEl = document.getElementById("scene");
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
sceneEl.prepend(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color("#ffffff");
scene.add(new THREE.AmbientLight(0xffffff, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.8);
sun.position.set(-0.4, -0.6, 1);
scene.add(sun);

const wmin = data.world.min, wmax = data.world.max;
const centre = new THREE.Vector3(...wmin.map((v, k) => (v + wmax[k]) / 2));
const diag = Math.hypot(...wmin.map((v, k) => wmax[k] - v));
const camera = new THREE.PerspectiveCamera(45, 1, diag / 1000, diag * 20);
camera.up.set(0, 0, 1);

function boxMesh(min, max, material) {
  const size = max.map((v, k) => Math.max(v - min[k], 1e-3));
  const geo = new THREE.BoxGeometry(...size);
  const mesh = new THREE.Mesh(geo, material);
  mesh.position.set(...min.map((v, k) => v + size[k] / 2));
  const edges = new THREE.LineSegments(
    new THREE.EdgesGeometry(geo),
    new THREE.LineBasicMaterial({ color: material.userData.edge }),
  );
  mesh.add(edges);
  return mesh;
}
const material = (kind) => {
  const m = {
    building: () => new THREE.MeshLambertMaterial({ color: "#a0a0a0" }),
    "no-fly": () => new THREE.MeshBasicMaterial({ color: "#dc3232", transparent: true, opacity: 0.15, depthWrite: false }),
    moving: () => new THREE.MeshLambertMaterial({ color: "#ff8c00", transparent: true, opacity: 0.7 }),
  }[kind]();
  m.userData.edge = { building: "#555555", "no-fly": "#dc3232", moving: "#b35f00" }[kind];
  return m;
};

// The flyable box, the ground and a grid on it.
const bounds = new THREE.Box3Helper(new THREE.Box3(new THREE.Vector3(...wmin), new THREE.Vector3(...wmax)), 0xbbbbbb);
scene.add(bounds);
const ground = new THREE.Mesh(
  new THREE.PlaneGeometry(wmax[0] - wmin[0], wmax[1] - wmin[1]),
  new THREE.MeshLambertMaterial({ color: "#eef0ea" }),
);
ground.position.set(centre.x, centre.y, wmin[2] - diag * 1e-4);
scene.add(ground);
const grid = new THREE.GridHelper(Math.max(wmax[0] - wmin[0], wmax[1] - wmin[1]), 10, 0xd0d0d0, 0xdedede);
grid.rotation.x = Math.PI / 2;
grid.position.set(centre.x, centre.y, wmin[2]);
scene.add(grid);

// What hover and click can find.
const pickable = [];
for (const o of data.world.obstacles) scene.add(boxMesh(o.min, o.max, material(o.kind)));
const movers = data.world.moving_obstacles.map((o) => {
  const mesh = boxMesh(o.min, o.max, material("moving"));
  mesh.userData.pick = { kind: "obstacle", item: o };
  scene.add(mesh);
  pickable.push(mesh);
  return { o, mesh, base: mesh.position.clone() };
});

// Agents: a disc of constant size on screen, drawn over everything (an agent
// hidden behind a building is still where it is), a trail behind it and its
// committed path ahead (dashed), both from one sampled polyline.
const MARKER_PX = 16;
const disc = (() => {
  const c = document.createElement("canvas");
  c.width = c.height = 64;
  const g = c.getContext("2d");
  g.fillStyle = "#000";
  g.beginPath(); g.arc(32, 32, 31, 0, 2 * Math.PI); g.fill();
  g.fillStyle = "#fff";
  g.beginPath(); g.arc(32, 32, 24, 0, 2 * Math.PI); g.fill();
  const tex = new THREE.CanvasTexture(c);
  tex.colorSpace = THREE.SRGBColorSpace;
  return tex;
})();
const agents = data.agents.map((a) => {
  const marker = new THREE.Sprite(new THREE.SpriteMaterial({
    map: disc, color: a.colour, sizeAttenuation: false, depthTest: false, transparent: true,
  }));
  marker.renderOrder = 10;
  marker.userData.pick = { kind: "agent", item: a };
  scene.add(marker);
  pickable.push(marker);
  const g = { a, marker, track: null, trail: null, ahead: null, times: [0], hasPath: false, pos: a.start.slice() };
  setPath(g, a.run ? a.run.legs : []);
  return g;
});
// (Re)builds an agent's trajectory and its two lines from its legs (the
// live view calls it again when the agent's committed plan arrives).
function setPath(g, legs) {
  for (const l of [g.trail, g.ahead]) {
    if (l) { scene.remove(l); l.geometry.dispose(); l.material.dispose(); }
  }
  g.track = new Track(g.a.start, legs);
  g.hasPath = g.track.curves.length > 0;
  const pts = g.track.samples(24);
  g.times = pts.map((p) => p[3]);
  const position = new THREE.Float32BufferAttribute(pts.flatMap((p) => p.slice(0, 3)), 3);
  const line = (mat) => {
    const geo = new THREE.BufferGeometry();
    geo.setAttribute("position", position);
    const l = new THREE.Line(geo, mat);
    scene.add(l);
    return l;
  };
  g.trail = line(new THREE.LineBasicMaterial({ color: g.a.colour }));
  g.ahead = line(new THREE.LineDashedMaterial({
    color: g.a.colour, dashSize: diag / 150, gapSize: diag / 200, transparent: true, opacity: 0.8,
  }));
  g.ahead.computeLineDistances();
}

// Tasks: coloured by winner (black: nobody), wireframe while pending, solid
// once its winner has arrived. In the live view: solid and unlit in the
// colour of the current winner (the auction runs; nothing is served yet).
const taskR = diag / 70;
const winnerColour = (w) => w == null ? "#000000" : data.agents[w].colour;
const tasks = data.tasks.map((t) => {
  const colour = winnerColour(t.winner);
  const mat = live ? new THREE.MeshBasicMaterial({ color: colour }) : new THREE.MeshLambertMaterial({ color: colour });
  const mesh = new THREE.Mesh(new THREE.OctahedronGeometry(taskR), mat);
  mesh.userData.pick = { kind: "task", item: t };
  scene.add(mesh);
  pickable.push(mesh);
  return { t, mesh, mat };
});

// ---------------------------------------------------------------- camera

const view = { azimuth: -2.2, elevation: 0.75, distance: diag * 1.2, target: centre.clone() };
function placeCamera() {
  const { azimuth: az, elevation: el, distance: d, target } = view;
  camera.position.set(
    target.x + d * Math.cos(el) * Math.cos(az),
    target.y + d * Math.cos(el) * Math.sin(az),
    target.z + d * Math.sin(el),
  );
  camera.lookAt(target);
}
function setView(name) {
  Object.assign(view, name === "top"
    ? { azimuth: -Math.PI / 2, elevation: Math.PI / 2 - 1e-3, distance: diag * 1.1 }
    : { azimuth: -2.2, elevation: 0.75, distance: diag * 1.2 });
  view.target.copy(centre);
  draw();
}

function resize() {
  const w = sceneEl.clientWidth, h = Math.max(sceneEl.clientHeight, 1);
  renderer.setSize(w, h);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
  // sizeAttenuation off: a sprite's scale is in view units at distance 1.
  const s = (MARKER_PX / h) * 2 * Math.tan((camera.fov * Math.PI) / 360);
  for (const g of agents) g.marker.scale.set(s, s, 1);
  draw();
}

// Orbit with the left button, pan with the right one or with shift, zoom
// with the wheel.
let drag = null;
renderer.domElement.addEventListener("contextmenu", (e) => e.preventDefault());
renderer.domElement.addEventListener("pointerdown", (e) => {
  drag = { x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey, moved: 0 };
  renderer.domElement.setPointerCapture(e.pointerId);
});
renderer.domElement.addEventListener("pointermove", (e) => {
  if (!drag) return hover(e);
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  drag.x = e.clientX; drag.y = e.clientY;
  drag.moved += Math.abs(dx) + Math.abs(dy);
  if (drag.pan) {
    const k = view.distance / sceneEl.clientHeight;
    const right = new THREE.Vector3().setFromMatrixColumn(camera.matrix, 0);
    const up = new THREE.Vector3().setFromMatrixColumn(camera.matrix, 1);
    view.target.addScaledVector(right, -dx * k).addScaledVector(up, dy * k);
  } else {
    view.azimuth -= dx * 0.01;
    view.elevation = Math.min(Math.PI / 2 - 1e-3, Math.max(0.02, view.elevation + dy * 0.01));
  }
  draw();
});
renderer.domElement.addEventListener("pointerup", (e) => {
  if (drag && drag.moved < 4) select(pick(e));
  drag = null;
});
renderer.domElement.addEventListener("wheel", (e) => {
  e.preventDefault();
  view.distance = Math.min(diag * 10, Math.max(diag * 0.05, view.distance * Math.exp(e.deltaY * 0.001)));
  draw();
}, { passive: false });

// ---------------------------------------------------------------- time

let now = 0;
function update(t) {
  now = Math.min(Math.max(t, 0), data.duration);
  for (const g of agents) {
    g.pos = g.track.positionAt(now);
    g.marker.position.set(...g.pos);
    const k = lastAtOrBefore(g.times, now);
    g.trail.geometry.setDrawRange(0, k + 1);
    g.ahead.geometry.setDrawRange(k, g.times.length - k);
    g.ahead.visible = g.hasPath && now < g.times[g.times.length - 1];
  }
  for (const m of movers) {
    const live = now >= m.o.start && now <= (m.o.end ?? Infinity);
    m.mesh.visible = live;
    m.mesh.position.copy(m.base).addScaledVector(new THREE.Vector3(...m.o.velocity), now);
  }
  let served = 0;
  for (const k of tasks) {
    k.mesh.position.set(...taskAt(k.t, now));
    const done = k.t.served_at != null && now >= k.t.served_at;
    served += done;
    k.mat.wireframe = !done && !live;
  }
  document.getElementById("clock").textContent = live
    ? `t = ${now.toFixed(1)} s of ${data.duration.toFixed(1)} s (horizon)`
    : `t = ${now.toFixed(1)} s of ${data.duration.toFixed(1)} s · ${served}/${tasks.length} served`;
  document.getElementById("scrub").value = now;
  if (selected) showDetails(selected);
}

function draw() {
  placeCamera();
  renderer.render(scene, camera);
}

let playing = false, speed = 1, last = null;
function frame(ts) {
  if (playing) {
    if (last != null) update(now + ((ts - last) / 1000) * speed);
    last = ts;
    if (now >= data.duration) setPlaying(false);
    draw();
  }
  requestAnimationFrame(frame);
}
function setPlaying(on) {
  if (on && now >= data.duration) update(0);
  playing = on;
  last = null;
  document.getElementById("play").innerHTML = on ? "&#10074;&#10074;" : "&#9654;";
}

// ---------------------------------------------------------------- details

const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" })[c]);
const swatch = (c) => `<span class="swatch" style="background:${c}"></span>`;
const agentName = (id) => id == null ? "nobody" : `${swatch(data.agents[id].colour)}${esc(data.agents[id].name)}`;
const num = (x, d = 1) => x == null ? "–" : Number(x).toFixed(d);
const fmtPos = (p) => `(${p.map((v) => v.toFixed(1)).join(", ")})`;
const row = (k, v, cls = "") => `<tr class="${cls}"><th>${esc(k)}</th><td>${v}</td></tr>`;

const raycaster = new THREE.Raycaster();
function pick(e) {
  const r = renderer.domElement.getBoundingClientRect();
  const ndc = new THREE.Vector2(((e.clientX - r.left) / r.width) * 2 - 1, -((e.clientY - r.top) / r.height) * 2 + 1);
  raycaster.setFromCamera(ndc, camera);
  const hit = raycaster.intersectObjects(pickable.filter((o) => o.visible), false)
    .sort((a, b) => (b.object.renderOrder - a.object.renderOrder) || (a.distance - b.distance))[0];
  return hit ? hit.object.userData.pick : null;
}
const tooltip = document.getElementById("tooltip");
function hover(e) {
  const p = pick(e);
  tooltip.hidden = !p;
  if (!p) return;
  const r = sceneEl.getBoundingClientRect();
  tooltip.style.left = `${e.clientX - r.left + 12}px`;
  tooltip.style.top = `${e.clientY - r.top + 12}px`;
  tooltip.innerHTML = p.kind === "agent" ? agentName(p.item.id) : esc(`${p.kind} ${p.item.name}`);
}

let selected = null;
function select(p) {
  selected = p;
  if (p) showDetails(p);
}
function showDetails(p) {
  const el = document.getElementById("details");
  const body = { agent: agentDetails, task: taskDetails, obstacle: obstacleDetails }[p.kind];
  el.innerHTML = "<h2>details</h2>" + body(p.item);
}
function agentDetails(a) {
  const g = agents[a.id];
  let h = `<table>${row("agent", `${agentName(a.id)} (id ${a.id})`)}`;
  h += row("now", `${fmtPos(g.pos)} at t = ${now.toFixed(1)} s`);
  h += row("limits", `${a.max_speed} m/s · capacity ${a.capacity} · radius ${a.radius} m`);
  const r = a.run;
  if (!r && live) return h + liveAgentDetails(a.id) + "</table>";
  if (!r) {
    h += row("result", `<span class="bad">no result file${a.killed_at_s != null ? `: killed ${num(a.killed_at_s)} s after launch` : ""}</span>`);
    return h + "</table>";
  }
  h += row("status", esc(r.status) + (r.released_after_stall ? " (released its tasks after a stall)" : ""));
  h += row("bundle", esc(r.bundle.join(", ") || "empty") + " <small>(selection order)</small>");
  h += row("finish", `${num(r.finish_time)} s`);
  h += "</table><table><tr><th>path</th><th>arrival</th><th>bid</th><th>state</th></tr>";
  r.path.forEach((name, i) => {
    const view = r.tasks.find((v) => v.task === name);
    const done = now >= r.arrivals[i];
    h += `<tr class="${done ? "off" : ""}"><td>${esc(name)}</td><td>${num(r.arrivals[i])} s</td><td>${num(view && view.bid, 2)}</td><td>${done ? "served" : "pending"}</td></tr>`;
  });
  h += "</table><table>";
  h += row("auction", `first bundle ${num(r.first_bundle_s, 2)} s · last change ${num(r.converged_after_s, 2)} s · agreed ${num(r.agreed_after_s, 2)} s`);
  const c = r.counters;
  h += row("messages", `${c.messages_sent} sent · ${c.messages_received} received · ${c.messages_rejected} rejected · ${c.netem_dropped} dropped by netem`);
  if (r.dead.length) h += row("saw die", r.dead.map(agentName).join(", "));
  if (r.restarted.length) h += row("saw restart", r.restarted.map(agentName).join(", "));
  if (r.unreachable.length) h += row("unreachable", r.unreachable.map(agentName).join(", "), "bad");
  return h + "</table>";
}
function obstacleDetails(o) {
  return `<table>${row("moving obstacle", esc(o.name))}${row("velocity", fmtPos(o.velocity) + " m/s")}${row("present", `${num(o.start)} – ${num(o.end)} s`)}</table>`;
}
function taskDetails(t) {
  if (live) return liveTaskDetails(t);
  const served = t.served_at != null && now >= t.served_at;
  let h = `<table>${row("task", esc(t.name))}`;
  h += row("where now", fmtPos(taskAt(t, now)) + (t.velocity.some((v) => v !== 0) ? ` moving ${fmtPos(t.velocity)} m/s` : ""));
  h += row("window", `${num(t.window[0])} – ${num(t.window[1])} s · reward ${t.reward} · service ${t.duration} s`);
  h += row("winner", agentName(t.winner) + (t.bid != null ? ` · bid ${num(t.bid, 2)}` : ""));
  if (t.conflict) h += row("conflict", "held by more than one committed path", "bad");
  h += row("state", t.served_at == null ? "never served" : served ? `served at ${num(t.served_at)} s` : `pending (served at ${num(t.served_at)} s)`);
  h += "</table><table><tr><th>agent</th><th>its final view: winner</th><th>bid</th></tr>";
  for (const a of data.agents) {
    const v = a.run && a.run.tasks.find((v) => v.task === t.name);
    if (v) h += `<tr><td>${agentName(a.id)}</td><td>${agentName(v.winner)}</td><td>${num(v.bid, 2)}</td></tr>`;
  }
  return h + '</table><p class="note">Bid history is not recorded by the agents yet: these are their final views.</p>';
}

// ---------------------------------------------------------------- panels

function header() {
  if (live) return liveHeader();
  const runs = data.agents.filter((a) => a.run);
  document.getElementById("mission").textContent = data.mission;
  document.getElementById("summary").textContent =
    ` · ${data.agents.length} agents (${runs.length} with results) · ${data.tasks.length} tasks ` +
    `(${data.tasks.filter((t) => t.winner != null).length} assigned) · horizon ${data.horizon} s`;
  document.getElementById("legend").innerHTML = "<h2>legend</h2>" +
    [["#a0a0a0", "building"], ["#dc3232", "no-fly zone"], ["#ff8c00", "moving obstacle"], ["#000000", "task nobody won"]]
      .map(([c, n]) => `<span>${swatch(c)}${n}</span>`).join(" ") +
    '<p class="note">Agents are discs with their trail (solid) and committed path ahead (dashed). ' +
    "Tasks are octahedra in their winner's colour: wireframe while pending, solid once served.</p>";
}

// One row per agent: its process's life on the wall clock and the moments
// its result file records. Seconds are from each process's own start.
function auctionChart() {
  const rows = data.agents;
  const end = Math.max(1, ...rows.map((a) => Math.max(a.run ? a.run.wall_time_s : 0, a.killed_at_s ?? 0)));
  const W = 320, left = 70, right = 22, rowH = 16, top = 18;
  const H = top + rows.length * rowH + 24;
  const x = (s) => left + (s / end) * (W - left - right);
  let s = `<svg viewBox="0 0 ${W} ${H}" xmlns="http://www.w3.org/2000/svg">`;
  const ticks = 5;
  for (let i = 0; i <= ticks; i++) {
    const v = (end * i) / ticks;
    s += `<line x1="${x(v)}" x2="${x(v)}" y1="${top - 4}" y2="${H - 20}" stroke="#eee"/>`;
    s += `<text x="${x(v)}" y="${H - 8}" text-anchor="middle" fill="#666">${v.toFixed(1)} s</text>`;
  }
  // Partitions injected by the scenario (netem, ms from each agent's start).
  for (const p of data.partitions || []) {
    const x0 = x(p.start_ms / 1000), x1 = x(Math.min(end, p.end_ms == null ? end : p.end_ms / 1000));
    const groups = p.groups.map((g) => "[" + g.map((k) => data.agents[k] ? data.agents[k].name : k).join(", ") + "]").join(" ");
    s += `<rect class="partition" x="${x0}" y="${top - 4}" width="${Math.max(1, x1 - x0)}" height="${H - 20 - top + 4}" fill="#d9534f" fill-opacity=".12">` +
      `<title>${esc(`partition ${groups} from ${(p.start_ms / 1000).toFixed(1)} s` + (p.end_ms == null ? ", never heals" : ` to ${(p.end_ms / 1000).toFixed(1)} s`))}</title></rect>`;
  }
  rows.forEach((a, i) => {
    const y = top + i * rowH + rowH / 2;
    const r = a.run;
    const c = r ? r.counters : null;
    const tip = r
      ? `${a.name}: ${r.status}; ${c.messages_sent} messages sent, ${c.messages_received} received, ${c.netem_dropped} dropped by netem` +
        (r.dead.length ? `; saw ${r.dead.map((d) => data.agents[d].name).join(", ")} die` : "")
      : `${a.name}: no result file`;
    s += `<g><title>${esc(tip)}</title>`;
    s += `<text x="${left - 6}" y="${y + 3}" text-anchor="end">${esc(a.name)}</text>`;
    if (r) {
      s += `<line x1="${x(0)}" x2="${x(r.wall_time_s)}" y1="${y}" y2="${y}" stroke="${a.colour}" stroke-width="3" stroke-opacity=".35"/>`;
      // Every bundle change the agent recorded, with its bundle as a tooltip.
      for (const b of r.bundle_changes || []) {
        s += `<line class="bundle-change" x1="${x(b.at_s)}" x2="${x(b.at_s)}" y1="${y - 5}" y2="${y + 5}" stroke="${a.colour}" stroke-width="1">` +
          `<title>${esc(`${a.name} at ${b.at_s.toFixed(2)} s: [${b.bundle.join(", ")}]`)}</title></line>`;
      }
      if (r.first_bundle_s != null) s += `<circle cx="${x(r.first_bundle_s)}" cy="${y}" r="3.5" fill="${a.colour}"/>`;
      s += `<rect x="${x(r.converged_after_s) - 3}" y="${y - 3}" width="6" height="6" fill="none" stroke="${a.colour}" stroke-width="1.5"/>`;
      if (r.agreed_after_s != null) s += `<path d="M${x(r.agreed_after_s) - 4} ${y} l3 3 l5 -6" fill="none" stroke="#111" stroke-width="1.5"/>`;
      if (r.dead.length) s += `<text x="${x(r.wall_time_s) + 2}" y="${y + 3}" fill="#c00">†${r.dead.length}</text>`;
    }
    if (a.killed_at_s != null) s += `<text x="${x(a.killed_at_s)}" y="${y + 4}" text-anchor="middle" fill="#c00" font-size="12">✕</text>`;
    s += "</g>";
  });
  s += `<text x="${left}" y="11" fill="#555">| bundle change  ● first bundle  □ last change  ✓ agreed  ✕ killed  ▮ partition</text>`;
  document.getElementById("auction-chart").innerHTML = s + "</svg>";
}

// ---------------------------------------------------------------- live

// The live view (cbba-report live, docs/replay.md): the server's /events
// stream sends a snapshot first, then an "agent" event per state message or
// liveliness change of an agent and a "plan" event per committed plan, each
// with the totals and every task's current winner (the server decides it).
const liveState = {
  connected: false, events: 0, messages: 0, rejected: 0, agreed: false,
  winners: data.tasks.map(() => null),
  agents: data.agents.map((a) => ({ id: a.id, alive: null, messages: 0, state: null })),
  plans: data.agents.map(() => null),
};
function applyTotals(u) {
  liveState.messages = u.messages;
  liveState.rejected = u.rejected;
  liveState.agreed = u.agreed;
  liveState.winners = u.winners;
  liveState.events++;
}
function applyPlan(id, plan) {
  liveState.plans[id] = plan;
  setPath(agents[id], plan ? [{ control_points: plan.curves }] : []);
}
function connectLive() {
  const es = new EventSource(live.events);
  // EventSource reconnects by itself; the next snapshot replaces everything.
  es.addEventListener("open", () => { liveState.connected = true; refreshLive(); });
  es.addEventListener("error", () => { liveState.connected = false; refreshLive(); });
  es.addEventListener("snapshot", (e) => {
    const s = JSON.parse(e.data);
    applyTotals(s);
    liveState.agents = s.agents;
    s.plans.forEach((plan, id) => { if (plan) applyPlan(id, plan); });
    refreshLive();
  });
  es.addEventListener("agent", (e) => {
    const u = JSON.parse(e.data);
    applyTotals(u);
    liveState.agents[u.id] = u.agent;
    refreshLive();
  });
  es.addEventListener("plan", (e) => {
    const u = JSON.parse(e.data);
    applyTotals(u);
    applyPlan(u.id, u.plan);
    refreshLive();
  });
}

// Many events may come per frame: the page redraws once per frame.
let livePending = false;
function refreshLive() {
  if (livePending) return;
  livePending = true;
  requestAnimationFrame(() => { livePending = false; showLive(); });
}
function liveStatus() {
  const alive = liveState.agents.filter((a) => a.alive).length;
  const heard = liveState.agents.filter((a) => a.state).length;
  return `live: ${heard} agents, ${liveState.messages} messages, ${liveState.agreed ? "agreed" : "not yet agreed"}` +
    ` · ${alive}/${data.agents.length} alive · ${liveState.plans.filter((p) => p).length} plans` +
    (liveState.connected ? "" : " · disconnected, retrying");
}
function showLive() {
  tasks.forEach((k, j) => k.mat.color.set(winnerColour(liveState.winners[j])));
  const st = document.getElementById("live-status");
  st.hidden = false;
  st.textContent = liveStatus();
  st.className = liveState.agreed ? "ok" : "";
  const name = (id) => esc(data.agents[id].name);
  const taskNames = (js) => js.map((j) => esc(data.tasks[j].name)).join(", ") || "–";
  let h = "<table><tr><th>agent</th><th>alive</th><th>msgs</th><th>state</th><th>bundle</th><th>plan</th></tr>";
  liveState.agents.forEach((a, id) => {
    const s = a.state;
    const phase = !s ? "unheard" : s.done ? "done" : s.bidding ? "bidding" : s.converged ? "converged" : "merging";
    h += `<tr><td>${swatch(data.agents[id].colour)}${name(id)}</td><td>${a.alive == null ? "?" : a.alive ? "yes" : "gone"}</td>` +
      `<td>${a.messages}</td><td>${phase}</td><td>${s ? taskNames(s.bundle) : "–"}</td>` +
      `<td>${liveState.plans[id] ? "yes" : "–"}</td></tr>`;
  });
  document.getElementById("auction-chart").innerHTML = h + "</table>";
  update(now);
  draw();
}
function liveHeader() {
  document.getElementById("mission").textContent = data.mission;
  document.getElementById("summary").textContent =
    ` · ${data.agents.length} agents · ${data.tasks.length} tasks · horizon ${data.horizon} s`;
  document.getElementById("legend").innerHTML = "<h2>legend</h2>" +
    [["#a0a0a0", "building"], ["#dc3232", "no-fly zone"], ["#ff8c00", "moving obstacle"], ["#000000", "task nobody holds"]]
      .map(([c, n]) => `<span>${swatch(c)}${n}</span>`).join(" ") +
    '<p class="note">Live: agents are discs at their start until their committed plan arrives, then along it ' +
    "(the timeline scrubs the plans). Tasks are octahedra in the colour of the agent that holds them now " +
    "(the highest of the agents' own claims).</p>";
  const auction = document.getElementById("auction");
  auction.querySelector("h2").textContent = "auction (live)";
  auction.querySelector(".note").textContent = "Each agent's latest state message as the observer heard it: " +
    "its liveliness token, messages received from it, its phase, the tasks it holds and its committed plan.";
  document.getElementById("live-status").hidden = false;
  document.getElementById("live-status").textContent = liveStatus();
}
function liveAgentDetails(id) {
  const a = liveState.agents[id], s = a.state;
  let h = row("alive", a.alive == null ? "no token seen" : a.alive ? "yes" : "token gone");
  h += row("messages", `${a.messages} received`);
  if (!s) return h + row("state", "not heard yet");
  h += row("state", `${s.bidding ? "bidding" : "bid"} · ${s.converged ? "converged" : "not converged"}${s.done ? " · done" : ""} · counter ${s.counter} · digest ${esc(s.digest)}`);
  h += row("holds", esc(s.bundle.map((j) => data.tasks[j].name).join(", ") || "nothing"));
  const plan = liveState.plans[id];
  const end = plan && plan.curves.length ? plan.curves[plan.curves.length - 1][1][3] : null;
  h += row("plan", plan ? `${plan.curves.length} segments${end != null ? ` to t = ${num(end)} s` : ""} (from ${agentName(plan.via)}'s book)` : "not heard yet");
  return h;
}
function liveTaskDetails(t) {
  const j = data.tasks.indexOf(t);
  let h = `<table>${row("task", esc(t.name))}`;
  h += row("where now", fmtPos(taskAt(t, now)));
  h += row("window", `${num(t.window[0])} – ${num(t.window[1])} s · reward ${t.reward} · service ${t.duration} s`);
  h += row("held by", agentName(liveState.winners[j]));
  h += "</table><table><tr><th>agent</th><th>its view now: winner</th><th>bid</th></tr>";
  liveState.agents.forEach((a, id) => {
    if (a.state) h += `<tr><td>${agentName(id)}</td><td>${agentName(a.state.winners[j])}</td><td>${num(a.state.bids[j], 2)}</td></tr>`;
  });
  return h + "</table>";
}

// ---------------------------------------------------------------- start

function start() {
  header();
  if (live) connectLive(); else auctionChart();
  const scrub = document.getElementById("scrub");
  scrub.max = data.duration;
  scrub.addEventListener("input", () => { setPlaying(false); update(Number(scrub.value)); draw(); });
  const speeds = [0.25, 0.5, 1, 2, 5, 10, 20, 50];
  const sel = document.getElementById("speed");
  sel.innerHTML = speeds.map((v) => `<option value="${v}">${v}×</option>`).join("");
  // About half a minute for the whole mission by default.
  speed = speeds.reduce((b, v) => (Math.abs(Math.log(v * 30 / data.duration)) < Math.abs(Math.log(b * 30 / data.duration)) ? v : b));
  sel.value = String(speed);
  sel.addEventListener("change", () => { speed = Number(sel.value); });
  document.getElementById("play").addEventListener("click", () => setPlaying(!playing));
  document.getElementById("view").addEventListener("change", (e) => setView(e.target.value));
  window.addEventListener("keydown", (e) => {
    if (e.code === "Space" && e.target.tagName !== "SELECT") { e.preventDefault(); setPlaying(!playing); }
  });
  window.addEventListener("resize", resize);
  const fragment = new URLSearchParams(location.hash.slice(1));
  update(Number(fragment.get("t")) || 0);
  resize();
  requestAnimationFrame(frame);
}

// The test interface: mission time in seconds, positions in CSS pixels of
// the viewport (null when behind the camera).
window.replay = {
  ready: false,
  duration: data.duration,
  agents: data.agents.map((a) => ({ id: a.id, name: a.name, colour: a.colour, hasRun: a.run != null })),
  get time() { return now; },
  setTime(t) { setPlaying(false); update(t); draw(); return now; },
  project: (id) => projectPoint(agents[id].marker.position),
  // Resolves after the browser has shown two more frames.
  frame: () => new Promise((res) => requestAnimationFrame(() => requestAnimationFrame(res))),
};

// The live view's test interface: what the stream brought, and where the
// page draws agents and tasks.
if (live) {
  window.live = {
    get ready() { return window.replay.ready; },
    get connected() { return liveState.connected; },
    get events() { return liveState.events; },
    get messages() { return liveState.messages; },
    get rejected() { return liveState.rejected; },
    get agreed() { return liveState.agreed; },
    get winners() { return liveState.winners.slice(); },
    get status() { return document.getElementById("live-status").textContent; },
    get agents() {
      return liveState.agents.map((a, id) => ({
        id, name: data.agents[id].name, colour: data.agents[id].colour, alive: a.alive, messages: a.messages,
        bidding: a.state ? a.state.bidding : null, bundle: a.state ? a.state.bundle : [],
        hasPlan: liveState.plans[id] != null,
      }));
    },
    get time() { return now; },
    setTime: (t) => window.replay.setTime(t),
    position: (id) => agents[id].pos.slice(),
    project: (id) => projectPoint(agents[id].marker.position),
    projectTask: (j) => projectPoint(tasks[j].mesh.position),
    taskColour: (j) => "#" + tasks[j].mat.color.getHexString(),
    frame: () => window.replay.frame(),
  };
}

// Viewport CSS pixels of a scene point (null when behind the camera).
function projectPoint(p) {
  const v = p.clone().project(camera);
  if (v.z > 1) return null;
  const r = renderer.domElement.getBoundingClientRect();
  return [r.left + ((v.x + 1) / 2) * r.width, r.top + ((1 - v.y) / 2) * r.height];
}

try {
  start();
  window.replay.ready = true;
  document.body.dataset.ready = "1";
} catch (e) {
  const f = document.getElementById("fatal");
  f.hidden = false;
  f.textContent = "The replay could not start: " + e.message;
  throw e;
}
