// The fieldassembly viewer: replays an executed assembly plan from the JSON embedded in the page.
// Conventions (frames, poses, stage clocks): docs/conventions.md; the data layout is documented in
// fieldassembly.app.viz.viewer.build_viewer_data. World coordinates are drawn inside a group flipped by
// scale(1 -1), so every transform below is written in world terms (x right, y up, CCW angles).
"use strict";
(function () {
  var SVG_NS = "http://www.w3.org/2000/svg";
  var ROLES = ["inserting", "inserted"];
  var SIDES = ["left", "right"];
  var BASE_FPS = 30;          // frames shown per second at speed 1
  var CONTACT_FRAMES = 12;    // a contact stays drawn this many frames after it happens
  var QUIVER_COLUMNS = 32;
  var CENTROID_PX = 4.5, CONTACT_PX = 3.5;  // marker radii in screen pixels, whatever the zoom

  var data = JSON.parse(document.getElementById("viewer-data").textContent);
  var frames = data.frames;
  var count = frames.t.length;
  var ws = data.workspace;
  var state = { frame: 0, time: frames.t[0], playing: false, speed: 1, carry: 0, last: 0,
                show: { left: true, right: true }, poses: null };

  function byId(id) { return document.getElementById(id); }

  function svg(tag, attrs, parent) {
    var node = document.createElementNS(SVG_NS, tag);
    for (var key in attrs) { node.setAttribute(key, attrs[key]); }
    if (parent) { parent.appendChild(node); }
    return node;
  }

  function html(tag, attrs, text, parent) {
    var node = document.createElement(tag);
    for (var key in attrs) { node.setAttribute(key, attrs[key]); }
    if (text !== undefined && text !== null) { node.textContent = text; }
    if (parent) { parent.appendChild(node); }
    return node;
  }

  // ---- geometry ---------------------------------------------------------------------------------

  function toWorld(pose, p) {
    var c = Math.cos(pose[2]), s = Math.sin(pose[2]);
    return [pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1]];
  }

  function ringPath(ring) {
    return "M" + ring.map(function (p) { return p[0] + " " + p[1]; }).join("L") + "Z";
  }

  function partPath(part) {
    return [part.shell].concat(part.holes).map(ringPath).join("");
  }

  // The part group's transform maps the part's own frame to the world: R(theta) q + (x, y).
  // String(number) is the shortest text that reads back as the same double, so tests can
  // recover the exact pose.
  function poseTransform(pose) {
    return "translate(" + String(pose[0]) + " " + String(pose[1]) + ") rotate(" +
      String(pose[2] * 180 / Math.PI) + ")";
  }

  function wrapAngle(a) {
    var w = a - 2 * Math.PI * Math.round(a / (2 * Math.PI));
    return w <= -Math.PI ? w + 2 * Math.PI : w;
  }

  // Errors as in execution.assembly_errors_batch: P1's centroid expressed in P2's frame against
  // where the assembly puts it, the wrapped relative angle error, and P2 against its target.
  function assemblyErrors(poses) {
    var p1 = poses.inserting, p2 = poses.inserted, rel = data.assembly.relative_pose;
    var c1 = data.parts.inserting.centroid, c2 = data.parts.inserted.centroid;
    var w1 = toWorld(p1, c1);
    var dx = w1[0] - p2[0], dy = w1[1] - p2[1];
    var c = Math.cos(p2[2]), s = Math.sin(p2[2]);
    var wanted = toWorld(rel, c1);
    var w2 = toWorld(p2, c2), goal2 = toWorld(data.targets.inserted, c2);
    return {
      position: Math.hypot(c * dx + s * dy - wanted[0], -s * dx + c * dy - wanted[1]),
      orientation: Math.abs(wrapAngle(p1[2] - p2[2] - rel[2])),
      inserted_position: Math.hypot(w2[0] - goal2[0], w2[1] - goal2[1]),
      inserted_orientation: Math.abs(wrapAngle(p2[2] - data.targets.inserted[2]))
    };
  }

  // ---- fields -----------------------------------------------------------------------------------

  // g(t) on the stage's own clock: a constant from its start on (a null start: always), FadeOut
  // 1 - sin((t - t0)/tau) on [t0, t0 + tau pi/2].
  function profileValue(profile, t) {
    if (profile.kind === "constant") { return (profile.start === null || t >= profile.start) ? profile.value : 0; }
    var s = (t - profile.t0) / profile.tau;
    return (s >= 0 && s <= Math.PI / 2) ? 1 - Math.sin(s) : 0;
  }

  function profilePeak(profile) {
    return profile.kind === "constant" ? Math.abs(profile.value) : 1;
  }

  // Sum of the terms at (x, y); gain(profile) gives each term's time factor.
  function fieldAt(terms, x, y, gain) {
    var fx = 0, fy = 0;
    terms.forEach(function (term) {
      for (var i = 0; i < term.halfplanes.length; i++) {
        var h = term.halfplanes[i];
        if (h[0] * x + h[1] * y > h[2]) { return; }
      }
      var g = gain(term.profile), A = term.A, b = term.b;
      fx += g * (A[0][0] * x + A[0][1] * y + b[0]);
      fy += g * (A[1][0] * x + A[1][1] * y + b[1]);
    });
    return [fx, fy];
  }

  // Grid cell centres; an even column count keeps every point off the dividing line x = 0.
  var grid = (function () {
    var rows = Math.max(2, Math.round(QUIVER_COLUMNS * ws.height / ws.width));
    var cell = Math.min(ws.width / QUIVER_COLUMNS, ws.height / rows), points = [];
    for (var j = 0; j < rows; j++) {
      for (var i = 0; i < QUIVER_COLUMNS; i++) {
        points.push([-ws.width / 2 + (i + 0.5) * ws.width / QUIVER_COLUMNS,
                     -ws.height / 2 + (j + 0.5) * ws.height / rows]);
      }
    }
    return { points: points, cell: cell };
  })();

  // One length scale per stage and half plane, from its terms at their peak, so arrows shrink as a
  // dynamic field fades; a weak push beside a strong radial hold stays visible.
  var quiverScale = data.stages.map(function (stage) {
    var peaks = {};
    SIDES.forEach(function (side) {
      peaks[side] = 0;
      grid.points.forEach(function (p) {
        var f = fieldAt(stage.fields[side].terms, p[0], p[1], profilePeak);
        peaks[side] = Math.max(peaks[side], Math.hypot(f[0], f[1]));
      });
    });
    return peaks;
  });

  // ---- the scene --------------------------------------------------------------------------------

  var scene = byId("scene");
  var world = svg("g", { id: "world", transform: "scale(1 -1)" }, scene);
  var W = ws.width / 2, H = ws.height / 2;
  svg("rect", { "class": "half left", x: -W, y: -H, width: W, height: 2 * H }, world);
  svg("rect", { "class": "half right", x: 0, y: -H, width: W, height: 2 * H }, world);
  svg("rect", { "class": "workspace", x: -W, y: -H, width: 2 * W, height: 2 * H }, world);
  var divider = svg("line", { "class": "divider", x1: ws.dividing_line_x, y1: -H, x2: ws.dividing_line_x, y2: H }, world);
  // A stage's dividing line n · p = offset, n = (cos angle, sin angle), drawn across the workspace: the paper's
  // x = 0, or a separation stage's line at any angle.
  function drawDivider(line) {
    var n = [Math.cos(line.angle), Math.sin(line.angle)];
    var foot = [n[0] * line.offset, n[1] * line.offset], t = [-n[1], n[0]], half = [W, H];
    var lo = -Infinity, hi = Infinity;
    // foot + s t inside |x| <= W, |y| <= H: clip the parameter s on each axis (Liang-Barsky)
    [0, 1].forEach(function (i) {
      if (Math.abs(t[i]) < 1e-12) { if (Math.abs(foot[i]) > half[i]) { lo = 1; hi = 0; } return; }
      var a = (-half[i] - foot[i]) / t[i], b = (half[i] - foot[i]) / t[i];
      lo = Math.max(lo, Math.min(a, b)); hi = Math.min(hi, Math.max(a, b));
    });
    divider.style.display = lo < hi ? "" : "none";
    if (lo < hi) {
      divider.setAttribute("x1", foot[0] + lo * t[0]); divider.setAttribute("y1", foot[1] + lo * t[1]);
      divider.setAttribute("x2", foot[0] + hi * t[0]); divider.setAttribute("y2", foot[1] + hi * t[1]);
    }
  }
  var mark = 0.02 * ws.width;
  SIDES.forEach(function (side) {
    var o = ws.origins[side];
    svg("path", { "class": "origin", d: "M" + (o[0] - mark) + " " + o[1] + "h" + 2 * mark +
                  "M" + o[0] + " " + (o[1] - mark) + "v" + 2 * mark }, world);
  });
  var quiver = {};
  SIDES.forEach(function (side) { quiver[side] = svg("g", { id: "quiver-" + side, "data-side": side }, world); });
  var trails = {}, groups = {}, centroidTrack = {};
  ROLES.forEach(function (role) {
    var part = data.parts[role];
    svg("path", { "class": "target " + role, d: partPath(part), "fill-rule": "evenodd",
                  transform: poseTransform(data.targets[role]), "data-role": role }, world);
  });
  ROLES.forEach(function (role) {
    trails[role] = svg("path", { "class": "trail " + role, d: "" }, world);
    var part = data.parts[role];
    var g = svg("g", { "class": "part", "data-role": role }, world);
    svg("path", { "class": "body", d: partPath(part) }, g);
    var c = part.centroid;
    svg("line", { "class": "heading", x1: c[0], y1: c[1], x2: c[0] + 0.45 * part.radius, y2: c[1] }, g);
    svg("circle", { "class": "centroid", cx: c[0], cy: c[1], r: 0.01 * ws.width }, g);
    groups[role] = g;
    centroidTrack[role] = frames.poses[role].map(function (pose) { return toWorld(pose, c); });
  });
  var contacts = svg("g", { id: "contacts" }, world);

  // ---- view: zoom, pan, fit ---------------------------------------------------------------------

  var view = null;
  // World units per screen pixel at the current zoom; markers keep their size on screen with it.
  var pixel = 0.0015 * ws.width;
  function setView(x, y, w, h) {
    view = { x: x, y: y, w: w, h: h };
    scene.setAttribute("viewBox", [x, y, w, h].join(" "));
    var ctm = scene.getScreenCTM();
    if (ctm && ctm.a > 0) { pixel = 1 / ctm.a; }
    scene.querySelectorAll("circle.centroid").forEach(function (node) { node.setAttribute("r", CENTROID_PX * pixel); });
    if (state.poses) { drawContacts(state.frame); }
  }
  window.addEventListener("resize", function () { if (view) { setView(view.x, view.y, view.w, view.h); } });

  // A world box [xmin, xmax, ymin, ymax]; the view's y axis points down, hence -ymax.
  function fitBox(box, margin) {
    var w = Math.max(box[1] - box[0], 1e-9), h = Math.max(box[3] - box[2], 1e-9);
    setView(box[0] - margin * w, -box[3] - margin * h, w * (1 + 2 * margin), h * (1 + 2 * margin));
  }

  function fitWorkspace() { fitBox([-W, W, -H, H], 0.03); }
  // the scene takes the workspace's proportions, so the workspace fills it without letterboxing
  scene.style.aspectRatio = String(ws.width / ws.height);

  function fitParts() {
    var xs = [], ys = [];
    ROLES.forEach(function (role) {
      data.parts[role].shell.forEach(function (p) {
        var q = toWorld(state.poses[role], p);
        xs.push(q[0]); ys.push(q[1]);
      });
    });
    fitBox([Math.min.apply(null, xs), Math.max.apply(null, xs), Math.min.apply(null, ys), Math.max.apply(null, ys)], 0.2);
  }

  function viewPoint(event) {
    var m = scene.getScreenCTM().inverse();
    return [m.a * event.clientX + m.c * event.clientY + m.e, m.b * event.clientX + m.d * event.clientY + m.f];
  }

  scene.addEventListener("wheel", function (event) {
    event.preventDefault();
    var p = viewPoint(event), k = Math.exp(0.0015 * event.deltaY);
    setView(p[0] - (p[0] - view.x) * k, p[1] - (p[1] - view.y) * k, view.w * k, view.h * k);
  }, { passive: false });

  // Drag pans by the pointer's movement, converted to view units at the scale the drag began with.
  var drag = null;
  scene.addEventListener("pointerdown", function (event) {
    if (event.button !== 0) { return; }
    drag = { x: event.clientX, y: event.clientY, view: view, scale: scene.getScreenCTM().a };
    scene.setPointerCapture(event.pointerId);
    scene.classList.add("dragging");
  });
  scene.addEventListener("pointermove", function (event) {
    if (!drag) { return; }
    setView(drag.view.x - (event.clientX - drag.x) / drag.scale, drag.view.y - (event.clientY - drag.y) / drag.scale,
            drag.view.w, drag.view.h);
  });
  function endDrag() { drag = null; scene.classList.remove("dragging"); }
  scene.addEventListener("pointerup", endDrag);
  scene.addEventListener("pointercancel", endDrag);
  byId("fit-parts").addEventListener("click", fitParts);
  byId("fit-workspace").addEventListener("click", fitWorkspace);

  // ---- time -------------------------------------------------------------------------------------

  // Largest frame index whose time is <= t (binary search over the increasing frame times).
  function frameAtOrBefore(t) {
    var lo = 0, hi = count - 1;
    if (t >= frames.t[hi]) { return hi; }
    while (hi - lo > 1) {
      var mid = (lo + hi) >> 1;
      if (frames.t[mid] <= t) { lo = mid; } else { hi = mid; }
    }
    return lo;
  }

  function stageAtTime(t) {
    var i = data.stages.length - 1;
    while (i > 0 && data.stages[i].start > t) { i--; }
    return i;
  }

  function framePoses(k) {
    return { inserting: frames.poses.inserting[k], inserted: frames.poses.inserted[k] };
  }

  // At a frame time the frame's own pose; between frames a linear blend of the two neighbours.
  function posesAt(t, k) {
    if (frames.t[k] === t || k === count - 1) { return framePoses(k); }
    var w = (t - frames.t[k]) / (frames.t[k + 1] - frames.t[k]), out = {};
    ROLES.forEach(function (role) {
      var a = frames.poses[role][k], b = frames.poses[role][k + 1];
      out[role] = [0, 1, 2].map(function (i) { return a[i] + w * (b[i] - a[i]); });
    });
    return out;
  }

  function setFrame(k) {
    k = Math.max(0, Math.min(count - 1, Math.round(Number(k))));
    show(frames.t[k], k, frames.stage[k], framePoses(k));
  }

  // The data keeps 12 significant digits, so a time within that of a frame's is that frame's time.
  var SNAP = 1e-11 * Math.max(1, frames.t[count - 1]);
  function setTime(t) {
    t = Math.max(frames.t[0], Math.min(frames.t[count - 1], Number(t)));
    var k = frameAtOrBefore(t);
    if (k + 1 < count && frames.t[k + 1] - t <= SNAP) { k += 1; }
    if (Math.abs(frames.t[k] - t) <= SNAP) { t = frames.t[k]; }
    var stage = frames.t[k] === t ? frames.stage[k] : stageAtTime(t);
    show(t, k, stage, posesAt(t, k));
  }

  // ---- drawing one moment -----------------------------------------------------------------------

  function drawQuiver(stageIndex, localTime) {
    var stage = data.stages[stageIndex];
    var gain = function (profile) { return profileValue(profile, localTime); };
    SIDES.forEach(function (side) {
      var group = quiver[side], scale = quiverScale[stageIndex][side];
      group.textContent = "";
      if (!state.show[side] || !(scale > 0)) { return; }
      grid.points.forEach(function (p) {
        var f = fieldAt(stage.fields[side].terms, p[0], p[1], gain);
        var size = Math.hypot(f[0], f[1]);
        if (!(size > 1e-9 * scale)) { return; }
        // arrows centred on their grid point, as matplotlib's pivot="mid"
        var len = 0.9 * grid.cell * size / scale, ux = f[0] / size, uy = f[1] / size;
        var x0 = p[0] - 0.5 * len * ux, y0 = p[1] - 0.5 * len * uy, x1 = p[0] + 0.5 * len * ux, y1 = p[1] + 0.5 * len * uy;
        var head = 0.35 * len, ca = Math.cos(0.45), sa = Math.sin(0.45);
        var hx1 = x1 - head * (ca * ux - sa * uy), hy1 = y1 - head * (sa * ux + ca * uy);
        var hx2 = x1 - head * (ca * ux + sa * uy), hy2 = y1 - head * (-sa * ux + ca * uy);
        svg("path", { "class": "arrow", "data-p": p[0] + " " + p[1], "data-f": f[0] + " " + f[1],
                      d: "M" + x0 + " " + y0 + "L" + x1 + " " + y1 + "M" + hx1 + " " + hy1 + "L" + x1 + " " + y1 +
                         "L" + hx2 + " " + hy2 }, group);
      });
    });
  }

  // The run's own contacts, per frame: [x, y, nx, ny, impulse, depth] (contact engine).
  var frameContacts = frames.contacts || [];

  // One length per unit impulse for the whole page: the largest impulse drawn is a tick of 6% of
  // the workspace width, so ticks compare across frames.
  var impulseScale = (function () {
    var biggest = 0;
    data.events.forEach(function (ev) {
      if (ev.kind !== "contact" || !ev.points) { return; }
      ev.impulses.forEach(function (j) { biggest = Math.max(biggest, Array.isArray(j) ? Math.hypot(j[0], j[1]) : Math.abs(j)); });
    });
    frameContacts.forEach(function (list) {
      list.forEach(function (c) { biggest = Math.max(biggest, Math.abs(c[4])); });
    });
    return biggest > 0 ? 0.06 * ws.width / biggest : 0;
  })();

  // At frame k: the contact points the contact engine found there, each with its normal impulse as
  // a tick along the normal (from P1 into P2); then the points of caller-given contact events of the
  // last CONTACT_FRAMES frames: a vector impulse is an arrow, a magnitude is a tick along the given
  // normal or else a circle.
  function drawContacts(k) {
    contacts.textContent = "";
    var dot = CONTACT_PX * pixel;
    var own = frameContacts[k] || [];
    if (own.length) {
      var group = svg("g", { "class": "contact run", "data-frame": k }, contacts);
      own.forEach(function (c) {
        svg("path", { "class": "impulse", "data-impulse": c[4],
                      d: "M" + c[0] + " " + c[1] + "l" + impulseScale * c[4] * c[2] + " " + impulseScale * c[4] * c[3] }, group);
        svg("circle", { "class": "contact-point", cx: c[0], cy: c[1], r: dot }, group);
      });
    }
    data.events.forEach(function (ev) {
      if (ev.kind !== "contact" || !ev.points || ev.frame > k || k - ev.frame > CONTACT_FRAMES) { return; }
      var fade = 1 - (k - ev.frame) / (CONTACT_FRAMES + 1);
      var group = svg("g", { "class": "contact", opacity: fade, "data-event-t": ev.t }, contacts);
      ev.points.forEach(function (p, i) {
        var j = ev.impulses[i];
        if (Array.isArray(j)) {
          svg("path", { "class": "impulse", d: "M" + p[0] + " " + p[1] + "l" + impulseScale * j[0] + " " + impulseScale * j[1] }, group);
        } else if (ev.normals) {
          var n = ev.normals[i], nn = Math.hypot(n[0], n[1]) || 1;
          svg("path", { "class": "impulse", d: "M" + p[0] + " " + p[1] + "l" + impulseScale * j * n[0] / nn + " " + impulseScale * j * n[1] / nn }, group);
        } else {
          svg("circle", { "class": "impulse", cx: p[0], cy: p[1], r: dot + impulseScale * Math.abs(j) }, group);
        }
        svg("circle", { "class": "contact-point", cx: p[0], cy: p[1], r: dot }, group);
      });
    });
  }

  function drawTrails(k, poses) {
    ROLES.forEach(function (role) {
      var track = centroidTrack[role], parts = [];
      for (var i = 0; i <= k; i++) { parts.push(track[i][0] + " " + track[i][1]); }
      var now = toWorld(poses[role], data.parts[role].centroid);
      parts.push(now[0] + " " + now[1]);
      trails[role].setAttribute("d", "M" + parts.join("L"));
    });
  }

  var readout = byId("readout");
  function row(label, value, cls) {
    var tr = html("tr", {}, null, readout);
    html("th", {}, label, tr);
    html("td", cls ? { "class": cls } : {}, value, tr);
  }

  function poseText(p) { return "(" + p.map(function (v) { return v.toFixed(4); }).join(", ") + ")"; }

  function drawReadout(t, k, stageIndex, poses) {
    var stage = data.stages[stageIndex], e = assemblyErrors(poses), tol = data.outcome.tolerance;
    readout.textContent = "";
    row("time", t.toFixed(4));
    row("stage", (stageIndex + 1) + "/" + data.stages.length + " " + stage.name);
    row("stage time", (t - stage.start).toFixed(4) + " of " + stage.duration.toFixed(4));
    row("frame", (k + 1) + " / " + count + (frames.t[k] === t ? "" : " (between)"));
    row("P1 (x, y, θ)", poseText(poses.inserting));
    row("P2 (x, y, θ)", poseText(poses.inserted));
    html("th", { colspan: 2, "class": "section" }, "errors against the assembly", html("tr", {}, null, readout));
    row("P1 in P2, position", e.position.toExponential(3), e.position <= tol.position ? "ok" : "bad");
    row("P1 in P2, angle", e.orientation.toExponential(3), e.orientation <= tol.orientation ? "ok" : "bad");
    row("P2 to target, position", e.inserted_position.toExponential(3));
    row("P2 to target, angle", e.inserted_orientation.toExponential(3));
    if (data.outcome.contact) {
      var own = frameContacts[k] || [], text = "none";
      if (own.length) {
        var impulse = 0, depth = 0;
        own.forEach(function (c) { impulse = Math.max(impulse, c[4]); depth = Math.max(depth, c[5]); });
        text = own.length + " · impulse " + impulse.toExponential(2) + " · depth " + depth.toExponential(2);
      }
      row("contacts", text, own.length ? "contact" : "");
    }
    return e;
  }

  var slider = byId("slider"), cursor, stageButtons = [];
  function show(t, k, stageIndex, poses) {
    state.time = t; state.frame = k; state.stage = stageIndex; state.poses = poses;
    ROLES.forEach(function (role) { groups[role].setAttribute("transform", poseTransform(poses[role])); });
    drawTrails(k, poses);
    drawQuiver(stageIndex, t - data.stages[stageIndex].start);
    drawDivider(data.stages[stageIndex].line);
    drawContacts(k);
    state.errors = drawReadout(t, k, stageIndex, poses);
    var stage = data.stages[stageIndex];
    byId("field-kinds").textContent = SIDES.map(function (side) {
      var peak = quiverScale[stageIndex][side];
      return side + ": " + stage.fields[side].kind + (peak > 0 ? " (a full-cell arrow is |f| = " + peak.toPrecision(3) + ")" : "");
    }).join(" · ");
    slider.value = String(k);
    cursor.style.left = (100 * k / (count - 1)) + "%";
    stageButtons.forEach(function (b, i) { b.classList.toggle("current", i === stageIndex); });
    byId("frame-label").textContent = "t = " + t.toFixed(3) + " / " + frames.t[count - 1].toFixed(3);
  }

  // ---- playback ---------------------------------------------------------------------------------

  var playButton = byId("play");
  // Playback walks the frames, which are denser where the parts move, at BASE_FPS x speed.
  function tick(now) {
    if (!state.playing) { return; }
    state.carry += (now - state.last) / 1000 * BASE_FPS * state.speed;
    state.last = now;
    var steps = Math.floor(state.carry);
    if (steps > 0) {
      state.carry -= steps;
      setFrame(Math.min(count - 1, state.frame + steps));
      if (state.frame >= count - 1) { pause(); return; }
    }
    requestAnimationFrame(tick);
  }

  function play() {
    if (state.playing) { return; }
    if (state.frame >= count - 1) { setFrame(0); }
    state.playing = true; state.carry = 0; state.last = performance.now();
    playButton.textContent = "Pause";
    requestAnimationFrame(tick);
  }

  function pause() {
    state.playing = false;
    playButton.textContent = "Play";
  }

  function toggle() { if (state.playing) { pause(); } else { play(); } }

  function step(delta) { pause(); setFrame(state.frame + delta); }

  playButton.addEventListener("click", toggle);
  byId("step-back").addEventListener("click", function () { step(-1); });
  byId("step-forward").addEventListener("click", function () { step(1); });
  byId("speed").addEventListener("change", function (event) { state.speed = Number(event.target.value); });
  slider.max = String(count - 1);
  slider.addEventListener("input", function () { pause(); setFrame(slider.value); });
  SIDES.forEach(function (side) {
    byId("show-field-" + side).addEventListener("change", function (event) {
      state.show[side] = event.target.checked;
      drawQuiver(state.stage, state.time - data.stages[state.stage].start);
    });
  });

  document.addEventListener("keydown", function (event) {
    var target = event.target;
    // leave keys to the speed menu and the checkboxes when they have the focus
    if (target.tagName === "SELECT" || (target.tagName === "INPUT" && target.type === "checkbox")) { return; }
    var handled = true;
    if (event.key === " ") { toggle(); }
    else if (event.key === "ArrowLeft") { step(-1); }
    else if (event.key === "ArrowRight") { step(1); }
    else if (event.key === "Home") { pause(); setFrame(0); }
    else if (event.key === "End") { pause(); setFrame(count - 1); }
    else { handled = false; }
    // the slider would move itself and a focused button would click itself on top of this
    if (handled) { event.preventDefault(); }
  });
  document.addEventListener("keyup", function (event) {
    if (event.key === " " && event.target.tagName === "BUTTON") { event.preventDefault(); }
  });

  // ---- timeline, stage buttons, events ----------------------------------------------------------

  var timeline = byId("timeline");
  function percent(k) { return (100 * k / (count - 1)) + "%"; }
  data.stages.forEach(function (stage, i) {
    var band = html("div", { "class": "band", title: stage.name + ": t " + stage.start.toFixed(3) + " to " + stage.end.toFixed(3) },
                    stage.name, timeline);
    band.style.left = percent(stage.start_frame);
    band.style.width = (100 * (stage.end_frame - stage.start_frame) / (count - 1)) + "%";
    band.addEventListener("click", function () { pause(); setFrame(stage.start_frame); });
    var button = html("button", { type: "button", "class": "stage-button", "data-stage": i,
                                  title: "jump to the start of " + stage.name }, (i + 1) + " " + stage.name,
                      byId("stage-buttons"));
    button.addEventListener("click", function () { pause(); setFrame(stage.start_frame); });
    stageButtons.push(button);
  });
  var list = byId("event-list");
  data.events.forEach(function (ev) {
    var text = "t " + ev.t.toFixed(4) + " · " + ev.kind + " · " + ev.label;
    var marker = html("div", { "class": "marker " + ev.kind, title: text, "data-kind": ev.kind }, null, timeline);
    marker.style.left = percent(ev.frame);
    var item = html("li", { "class": ev.kind }, text, list);
    [marker, item].forEach(function (node) {
      node.addEventListener("click", function () { pause(); setFrame(ev.frame); });
    });
  });
  if (!data.events.length) { html("li", {}, "none", list); }
  cursor = html("div", { id: "cursor" }, null, timeline);

  // ---- start ------------------------------------------------------------------------------------

  fitWorkspace();
  setFrame(0);

  // For tests and for the console: the same functions the controls call.
  window.viewer = {
    data: data,
    setFrame: function (k) { pause(); setFrame(k); },
    setTime: function (t) { pause(); setTime(t); },
    currentTime: function () { return state.time; },
    currentFrame: function () { return state.frame; },
    currentStage: function () { return state.stage; },
    frameCount: function () { return count; },
    poses: function () { return JSON.parse(JSON.stringify(state.poses)); },
    errors: function () { return Object.assign({}, state.errors); },
    play: play,
    pause: pause,
    isPlaying: function () { return state.playing; },
    fieldAt: function (stageIndex, side, x, y, localTime) {
      return fieldAt(data.stages[stageIndex].fields[side].terms, x, y, function (p) { return profileValue(p, localTime); });
    },
    viewBox: function () { return Object.assign({}, view); }
  };
})();
