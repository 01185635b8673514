/* The job map: draws the layers of workers/map_layers.py (embedded in the page as JSON) as
 * SVG. Hand-written and served inline by the app: no library, no tiles, nothing from another
 * host (ships are often offline). Text from the request goes in through textContent only. */
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("map-data").textContent);
  var NS = "http://www.w3.org/2000/svg";
  var VIRIDIS = ["#440154", "#472d7b", "#3b528b", "#2c728e", "#21918c", "#28ae80",
                 "#5ec962", "#addc30", "#fde725"];
  var M = { left: 78, right: 16, top: 14, bottom: 52 };
  var LONG_SIDE = 900;

  function el(name, attrs, parent) {
    var node = document.createElementNS(NS, name);
    for (var k in attrs) { node.setAttribute(k, attrs[k]); }
    if (parent) { parent.appendChild(node); }
    return node;
  }
  function html(name, text, parent, cls) {
    var node = document.createElement(name);
    if (text !== undefined && text !== null) { node.textContent = text; }
    if (cls) { node.className = cls; }
    if (parent) { parent.appendChild(node); }
    return node;
  }
  function hex(c) { return [1, 3, 5].map(function (i) { return parseInt(c.substr(i, 2), 16); }); }
  // Viridis up to 0.9 (as driftfleet/plot.py): its palest yellow would vanish on the sea.
  function viridis(t) {
    t = Math.min(1, Math.max(0, t)) * 0.9 * (VIRIDIS.length - 1);
    var i = Math.min(VIRIDIS.length - 2, Math.floor(t)), f = t - i;
    var a = hex(VIRIDIS[i]), b = hex(VIRIDIS[i + 1]);
    return "rgb(" + a.map(function (x, k) { return Math.round(x + f * (b[k] - x)); }).join(",") + ")";
  }
  function duration(s) {
    if (s === null || s === undefined || !isFinite(s)) { return "-"; }
    var h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = Math.round(s % 60);
    if (r === 60) { m += 1; r = 0; }
    return (h ? h + " h " : "") + (h || m ? m + " min " : "") + r + " s";
  }
  function clock(s) {
    var t = Math.round(s), h = Math.floor(t / 3600), m = Math.floor((t % 3600) / 60);
    var pad = function (n) { return (n < 10 ? "0" : "") + n; };
    return h + ":" + pad(m) + ":" + pad(t % 60);
  }
  function fixed(x, d) { return x === null || x === undefined ? "-" : Number(x).toFixed(d); }
  function niceTicks(lo, hi, count) {
    var raw = (hi - lo) / count, mag = Math.pow(10, Math.floor(Math.log10(raw)));
    // 1, 2 and 5 steps only: their labels need no more digits than the step's magnitude.
    var step = [1, 2, 5, 10].map(function (f) { return f * mag; })
      .filter(function (s) { return s >= raw; })[0];
    var ticks = [];
    for (var t = Math.ceil(lo / step) * step; t <= hi + 1e-9 * step; t += step) { ticks.push(t); }
    return { ticks: ticks, digits: Math.max(0, -Math.floor(Math.log10(step) + 1e-9)) };
  }

  // Data -> screen: y grows north, and geographic frames stretch y by `aspect`.
  var e = data.extent, aspect = data.aspect;
  var dw = e[2] - e[0], dh = (e[3] - e[1]) * aspect;
  var pw = dw >= dh ? LONG_SIDE : LONG_SIDE * dw / dh;
  var ph = dw >= dh ? LONG_SIDE * dh / dw : LONG_SIDE;
  function sx(x) { return M.left + (x - e[0]) / dw * pw; }
  function sy(y) { return M.top + ph - (y - e[1]) * aspect / dh * ph; }

  var svg = document.getElementById("map");
  svg.setAttribute("viewBox", "0 0 " + (M.left + pw + M.right) + " " + (M.top + ph + M.bottom));
  el("rect", { x: M.left, y: M.top, width: pw, height: ph, fill: "#f7fbff", stroke: "#555" }, svg);

  // Axes, with a light grid under everything.
  var grid = el("g", { "class": "grid" }, svg), axis = el("g", { "class": "axis" }, svg);
  var xt = niceTicks(e[0], e[2], 8), yt = niceTicks(e[1], e[3], 8);
  xt.ticks.forEach(function (t) {
    el("line", { x1: sx(t), x2: sx(t), y1: M.top, y2: M.top + ph }, grid);
    el("line", { x1: sx(t), x2: sx(t), y1: M.top + ph, y2: M.top + ph + 5 }, axis);
    el("text", { x: sx(t), y: M.top + ph + 19, "text-anchor": "middle" }, axis)
      .textContent = t.toFixed(xt.digits);
  });
  yt.ticks.forEach(function (t) {
    el("line", { y1: sy(t), y2: sy(t), x1: M.left, x2: M.left + pw }, grid);
    el("line", { y1: sy(t), y2: sy(t), x1: M.left - 5, x2: M.left }, axis);
    el("text", { x: M.left - 8, y: sy(t) + 4, "text-anchor": "end" }, axis)
      .textContent = t.toFixed(yt.digits);
  });
  el("text", { x: M.left + pw / 2, y: M.top + ph + 44, "text-anchor": "middle" }, axis)
    .textContent = data.axes[0];
  el("text", { x: 16, y: M.top + ph / 2, "text-anchor": "middle",
               transform: "rotate(-90 16 " + (M.top + ph / 2) + ")" }, axis)
    .textContent = data.axes[1];

  var clip = el("clipPath", { id: "plot-area" }, el("defs", {}, svg));
  el("rect", { x: M.left, y: M.top, width: pw, height: ph }, clip);
  var plot = el("g", { "clip-path": "url(#plot-area)" }, svg);

  // The current: an arrow per lattice node, length and colour by speed.
  var f = data.field;
  if (f) {
    var g = el("g", { "class": "field" }, plot);
    var cell = Math.min(f.spacing[0] / dw * pw, f.spacing[1] * aspect / dh * ph);
    var span = f.speed_max - f.speed_min;
    f.points.forEach(function (p, i) {
      var u = f.u[i], v = f.v[i], s = Math.hypot(u, v);
      if (s === 0) { return; }
      var len = 0.85 * cell * (f.speed_max > 0 ? s / f.speed_max : 0);
      var ux = u / s, uy = -v / s;  // screen y points down
      var x0 = sx(p[0]) - ux * len / 2, y0 = sy(p[1]) - uy * len / 2;
      var x1 = x0 + ux * len, y1 = y0 + uy * len, h = Math.min(6, 0.4 * len + 2);
      var colour = viridis(span > 0 ? (s - f.speed_min) / span : 0.5);
      el("line", { x1: x0, y1: y0, x2: x1, y2: y1, stroke: colour, "stroke-width": 1.6 }, g);
      el("path", { d: "M" + x1 + "," + y1 + "L" + (x1 - h * ux + 0.5 * h * uy) + "," +
        (y1 - h * uy - 0.5 * h * ux) + "L" + (x1 - h * ux - 0.5 * h * uy) + "," +
        (y1 - h * uy + 0.5 * h * ux) + "Z", fill: colour }, g);
    });
  }

  // Obstacles and land: each polygon's rings in one path, so holes stay open (evenodd).
  var og = el("g", { "class": "obstacles" }, plot);
  data.obstacles.forEach(function (rings) {
    var d = rings.map(function (ring) {
      return "M" + ring.map(function (p) { return sx(p[0]) + "," + sy(p[1]); }).join("L") + "Z";
    }).join("");
    el("path", { d: d, fill: "#8c8c8c", "fill-opacity": 0.85, stroke: "#4d4d4d",
                 "fill-rule": "evenodd" }, og);
  });

  // Routes: the planned path, an arrowhead every ~80 px along it, the start as a square.
  var rg = el("g", { "class": "routes" }, plot);
  var groups = {};
  function arrowheads(points, colour, parent) {
    var next = 40;
    for (var i = 1, walked = 0; i < points.length; i++) {
      var a = points[i - 1], b = points[i], len = Math.hypot(b[0] - a[0], b[1] - a[1]);
      while (len > 0 && walked + len >= next) {
        var t = (next - walked) / len, ux = (b[0] - a[0]) / len, uy = (b[1] - a[1]) / len;
        var x = a[0] + t * (b[0] - a[0]), y = a[1] + t * (b[1] - a[1]);
        el("path", { d: "M" + (x + 6 * ux) + "," + (y + 6 * uy) + "L" + (x - 5 * ux + 4.5 * uy) +
          "," + (y - 5 * uy - 4.5 * ux) + "L" + (x - 5 * ux - 4.5 * uy) + "," +
          (y - 5 * uy + 4.5 * ux) + "Z", fill: colour }, parent);
        next += 80;
      }
      walked += len;
    }
  }
  function etaText(r) {
    return r.vehicle + " (" + r.capability + "): " + (r.stops.length ? r.stops.map(function (s) {
      return s.target + " at " + duration(s.eta);
    }).join(", ") : "idle");
  }
  data.routes.forEach(function (r) {
    var group = el("g", { "class": "route-group" }, rg);
    groups[r.vehicle] = group;
    var pts = r.coordinates.map(function (p) { return [sx(p[0]), sy(p[1])]; });
    var start = pts[0];
    if (pts.length > 1) {
      var d = "M" + pts.map(function (p) { return p[0] + "," + p[1]; }).join("L");
      el("path", { d: d, "class": "route", stroke: r.colour }, group);
      arrowheads(pts, r.colour, group);
      var hit = el("path", { d: d, "class": "route-hit" }, group);
      el("title", {}, hit).textContent = etaText(r);
    }
    var square = el("rect", { x: start[0] - 5, y: start[1] - 5, width: 10, height: 10,
                              fill: r.colour, stroke: "#000", "stroke-width": 1 }, group);
    el("title", {}, square).textContent = etaText(r);
    el("text", { x: start[0] + 8, y: start[1] + 14, "class": "vehicle-label", fill: r.colour },
       group).textContent = r.vehicle;
    group.addEventListener("mouseenter", function () { select(r.vehicle); });
    group.addEventListener("click", function () { select(r.vehicle, true); });
  });

  // Targets: a ring and "id demands", placed where it overlaps the fewest other labels.
  var tg = el("g", { "class": "targets" }, plot);
  var placed = [];
  var OFFSETS = [[7, -5, "start"], [-7, -5, "end"], [0, -9, "middle"], [0, 16, "middle"]];
  data.targets.forEach(function (t) {
    var x = sx(t.position[0]), y = sy(t.position[1]);
    var circle = el("circle", { cx: x, cy: y, r: 4.5, fill: "#fff", stroke: "#000",
                                "stroke-width": 1.5 }, tg);
    var by = Object.keys(t.visited_by).map(function (c) { return c + ": " + t.visited_by[c]; });
    el("title", {}, circle).textContent = t.id + " demands " + t.demands.join(", ") +
      (by.length ? "; visited by " + by.join(", ") : "");
    var text = t.id + " " + t.demands.join("·"), w = 5.6 * text.length, best = null;
    OFFSETS.forEach(function (o) {
      var x0 = o[2] === "start" ? x + o[0] : o[2] === "end" ? x + o[0] - w : x - w / 2;
      var box = [x0, y + o[1] - 9, x0 + w, y + o[1] + 2];
      var hits = placed.filter(function (b) {
        return b[0] < box[2] && box[0] < b[2] && b[1] < box[3] && box[1] < b[3];
      }).length;
      // Never cut a label at the frame: leaving the plot counts as many overlaps.
      if (box[0] < M.left || box[2] > M.left + pw || box[1] < M.top || box[3] > M.top + ph) {
        hits += 100;
      }
      if (best === null || hits < best.hits) { best = { hits: hits, box: box, o: o }; }
    });
    placed.push(best.box);
    el("text", { x: x + best.o[0], y: y + best.o[1], "text-anchor": best.o[2],
                 "class": "target-label" }, tg).textContent = text;
  });

  // The legend: figures, vehicles (click or hover for ETAs), the field's colour scale.
  var legend = document.getElementById("legend"), L = data.legend;
  html("h1", data.name || "driftfleet job", legend);
  var figures = html("table", null, legend, "figures");
  [["algorithm", L.algorithm + " (seed " + L.seed + ")"],
   ["objective", fixed(L.objective, 1) + " s (" + duration(L.objective) + ")"],
   ["lower bound", fixed(L.lower_bound, 1) + " s (certified)"],
   ["q", fixed(L.q, 3)],
   ["paper bound", fixed(L.paper_lower_bound, 1) + " s"],
   ["paper q", fixed(L.paper_q, 3)],
   ["frame", data.crs === "local" ? "local metres" : data.crs]].forEach(function (row) {
    var tr = html("tr", null, figures);
    html("td", row[0], tr); html("td", row[1], tr);
  });
  html("h2", "Vehicles", legend);
  html("div", "Hover over or click a route or a row for its ETAs.", legend, "hint");
  var vt = html("table", null, legend), rows = {};
  var head = html("tr", null, vt);
  ["", "vehicle", "cap.", "targets", "h:mm:ss"].forEach(function (h, i) {
    html("th", h, head, i > 2 ? "num" : "");
  });
  data.routes.forEach(function (r) {
    var tr = html("tr", null, vt, "vehicle");
    var sw = html("span", null, html("td", null, tr), "swatch");
    sw.style.background = r.colour;
    html("td", r.vehicle, tr); html("td", r.capability, tr);
    html("td", String(r.stops.length), tr, "num"); html("td", clock(r.travel_time), tr, "num");
    tr.addEventListener("mouseenter", function () { select(r.vehicle); });
    tr.addEventListener("click", function () { select(r.vehicle, true); });
    rows[r.vehicle] = tr;
  });
  html("h2", "ETAs", legend);
  var etas = html("div", null, legend);
  etas.id = "etas";
  html("div", "(no route selected)", etas, "hint");
  var pinned = null;
  function select(vehicle, pin) {
    if (pinned && !pin) { return; }
    pinned = pin ? (pinned === vehicle ? null : vehicle) : pinned;
    rg.setAttribute("class", "routes dim");
    Object.keys(groups).forEach(function (v) {
      groups[v].setAttribute("class", "route-group" + (v === vehicle ? " selected" : ""));
      rows[v].className = "vehicle" + (v === vehicle ? " selected" : "");
    });
    var r = data.routes.filter(function (x) { return x.vehicle === vehicle; })[0];
    etas.textContent = "";
    html("div", r.vehicle + " (" + r.capability + ", " + r.speed + " m/s)" +
         (pinned ? ", pinned: click again to release" : ""), etas);
    var table = html("table", null, etas);
    r.stops.forEach(function (s) {
      var tr = html("tr", null, table);
      html("td", s.target, tr); html("td", duration(s.eta), tr, "num");
      html("td", fixed(s.eta, 0) + " s", tr, "num");
    });
    if (!r.stops.length) { html("div", "idle", etas, "hint"); }
  }
  svg.addEventListener("mouseleave", function () {
    if (pinned) { return; }
    rg.setAttribute("class", "routes");
    Object.keys(groups).forEach(function (v) {
      groups[v].setAttribute("class", "route-group");
      rows[v].className = "vehicle";
    });
  });

  html("h2", "Current", legend);
  if (f) {
    var bar = document.createElementNS(NS, "svg");
    bar.setAttribute("viewBox", "0 0 280 44");
    legend.appendChild(bar);
    var grad = el("linearGradient", { id: "speed-scale" }, el("defs", {}, bar));
    for (var i = 0; i <= 10; i++) {
      el("stop", { offset: (10 * i) + "%", "stop-color": viridis(i / 10) }, grad);
    }
    el("rect", { x: 10, y: 4, width: 260, height: 14, fill: "url(#speed-scale)" }, bar);
    el("text", { x: 10, y: 36, "font-size": 12 }, bar).textContent = fixed(f.speed_min, 3);
    el("text", { x: 270, y: 36, "font-size": 12, "text-anchor": "end" }, bar)
      .textContent = fixed(f.speed_max, 3);
    el("text", { x: 140, y: 36, "font-size": 12, "text-anchor": "middle" }, bar)
      .textContent = "speed (m/s)";
  } else {
    html("div", "not drawn (caller-given travel times, or a field this map cannot sample)",
         legend, "hint");
  }
  html("h2", "Key", legend);
  var key = document.createElementNS(NS, "svg");
  key.setAttribute("viewBox", "0 0 280 66");
  legend.appendChild(key);
  el("circle", { cx: 14, cy: 11, r: 4.5, fill: "#fff", stroke: "#000", "stroke-width": 1.5 }, key);
  el("text", { x: 28, y: 15, "font-size": 12 }, key).textContent = "target: id and demands";
  el("rect", { x: 9, y: 27, width: 10, height: 10, fill: "#888", stroke: "#000" }, key);
  el("text", { x: 28, y: 36, "font-size": 12 }, key).textContent = "vehicle start";
  el("rect", { x: 6, y: 47, width: 16, height: 12, fill: "#8c8c8c", stroke: "#4d4d4d" }, key);
  el("text", { x: 28, y: 58, "font-size": 12 }, key).textContent = "obstacle or land";
  // A link can open the map with one vehicle's ETAs shown: .../map#vehicle=V3
  // A malformed hash (bad %-escape, "__proto__") selects nothing instead of throwing.
  var wanted = "";
  try { wanted = decodeURIComponent(location.hash.replace(/^#vehicle=/, "")); } catch (e) { wanted = ""; }
  if (Object.prototype.hasOwnProperty.call(groups, wanted)) { select(wanted, true); }
  document.body.setAttribute("data-rendered", "true");
})();
