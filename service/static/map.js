/* The job map: draws the layers of workers/outputs/map_layers.py (embedded in the page as
 * JSON) on Leaflet, vendored and inlined by service/routes/maps.py: nothing is fetched from
 * another host unless the operator set a basemap (DRIFTFLEET_MAP_TILE_URL). Geographic
 * results are lon/lat on Leaflet's Web Mercator; local-metre results on L.CRS.Simple, where a
 * map unit is a metre (so the scale bar reads metres there too). Text from the request goes in
 * through textContent only. */
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("map-data").textContent);
  var geo = data.crs === "EPSG:4326";
  var colours = data.colours;
  var VIRIDIS = ["#440154", "#472d7b", "#3b528b", "#2c728e", "#21918c", "#28ae80",
                 "#5ec962", "#addc30", "#fde725"];
  var ARROWS_PER_DIAGONAL = 14;  // route arrowheads: one every 1/14 of the extent's diagonal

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
  function clock(s) {
    if (s === null || s === undefined || !isFinite(s)) { return "-"; }
    var t = Math.round(s), h = Math.floor(t / 3600), m = Math.floor((t % 3600) / 60);
    var pad = function (n) { return (n < 10 ? "0" : "") + n; };
    return h + ":" + pad(m) + ":" + pad(t % 60);
  }
  function fixed(x, d) { return x === null || x === undefined ? "-" : Number(x).toFixed(d); }
  function utc(s) {
    // The instant s seconds after the mission's start_time (RFC 3339), when it has one.
    var t0 = Date.parse(data.legend.start_time || "");
    return isFinite(t0) ? new Date(t0 + 1000 * s).toISOString().replace(".000Z", "Z") : null;
  }
  function when(s) { var u = utc(s); return clock(s) + (u ? " (" + u + ")" : ""); }
  // Leaflet puts string content in with innerHTML: every text from the request goes in as a
  // node instead.
  function text(t) { var node = document.createElement("span"); node.textContent = t; return node; }
  function ll(p) { return L.latLng(p[1], p[0]); }  // [x, y] / [lon, lat] -> Leaflet's [y, x]

  // Metres per map unit east and north near the middle of the extent (1 in a local frame).
  var e = data.extent, midLat = 0.5 * (e[1] + e[3]);
  var perUnit = geo ? [111320 * Math.cos(midLat * Math.PI / 180), 110574] : [1, 1];

  var options = { zoomSnap: 0.25, zoomDelta: 0.5, wheelPxPerZoomLevel: 90,
                  renderer: L.svg({ padding: 0.5 }) };
  if (!geo) { options.crs = L.CRS.Simple; options.minZoom = -18; options.maxZoom = 18; }
  else { options.maxZoom = 20; }
  var map = L.map("map", options);
  map.attributionControl.setPrefix(
    '<a href="https://leafletjs.com" title="A JavaScript library for interactive maps">Leaflet</a>');
  var bounds = L.latLngBounds(ll([e[0], e[1]]), ll([e[2], e[3]]));
  map.fitBounds(bounds);
  if (data.basemap) {
    L.tileLayer(data.basemap.url, { attribution: "", maxZoom: 20 }).addTo(map);
    // Attribution as plain text (the setting is not HTML).
    var credit = document.createElement("span");
    credit.textContent = data.basemap.attribution;
    map.attributionControl.addAttribution(credit.outerHTML);
  }
  L.control.scale({ imperial: false, maxWidth: 160 }).addTo(map);

  // Where the pointer is, in the map's frame.
  var Position = L.Control.extend({
    onAdd: function () {
      var div = L.DomUtil.create("div", "map-position");
      div.textContent = data.axes.join(", ");
      map.on("mousemove", function (ev) {
        var p = ev.latlng;
        div.textContent = geo ? p.lng.toFixed(5) + " °E, " + p.lat.toFixed(5) + " °N"
                              : "x " + p.lng.toFixed(1) + " m, y " + p.lat.toFixed(1) + " m";
      });
      return div;
    }
  });
  new Position({ position: "bottomright" }).addTo(map);

  // Panes, bottom to top: the grid, the current, land, obstacles, routes, markers (Leaflet's).
  [["grid", 250], ["field", 300], ["land", 350], ["obstacles", 360], ["routes", 420]]
    .forEach(function (p) { map.createPane(p[0]).style.zIndex = p[1]; });

  // A light grid of round coordinates (degrees or metres) with labels at the map's left and
  // bottom edges, redrawn as the view moves: the axes of the old picture, for reading
  // positions off the map.
  function niceStep(span, count) {
    var raw = span / count, mag = Math.pow(10, Math.floor(Math.log10(raw)));
    // 1, 2 and 5 steps only: their labels need no more digits than the step's magnitude.
    var step = [1, 2, 5, 10].map(function (k) { return k * mag; })
      .filter(function (x) { return x >= raw; })[0];
    return { step: step, digits: Math.max(0, -Math.floor(Math.log10(step) + 1e-9)) };
  }
  var gridLayer = L.layerGroup().addTo(map);
  var gridLabels = L.DomUtil.create("div", "grid-labels", map.getContainer());
  function drawGrid() {
    gridLayer.clearLayers();
    gridLabels.textContent = "";
    var b = map.getBounds(), size = map.getSize();
    var w = b.getWest(), east = b.getEast(), s = b.getSouth(), n = b.getNorth();
    var xs = niceStep(east - w, 7), ys = niceStep(n - s, 7);
    function label(textValue, x, y, cls) {
      // Keep clear of the zoom buttons (top left), the scale bar (bottom left) and the
      // position and attribution (bottom right).
      if (cls === "y" ? y < 80 || y > size.y - 40 : x < 130 || x > size.x - 260) { return; }
      var node = html("span", textValue, gridLabels, "grid-label " + cls);
      node.style.left = x + "px"; node.style.top = y + "px";
    }
    for (var x = Math.ceil(w / xs.step) * xs.step; x <= east; x += xs.step) {
      L.polyline([[s, x], [n, x]], { pane: "grid", color: "#dfe5ec", weight: 1,
                                     interactive: false, className: "graticule" }).addTo(gridLayer);
      label(x.toFixed(xs.digits) + (geo ? "°" : ""), map.latLngToContainerPoint([s, x]).x,
            size.y - 16, "x");
    }
    for (var y = Math.ceil(s / ys.step) * ys.step; y <= n; y += ys.step) {
      L.polyline([[y, w], [y, east]], { pane: "grid", color: "#dfe5ec", weight: 1,
                                        interactive: false, className: "graticule" }).addTo(gridLayer);
      label(y.toFixed(ys.digits) + (geo ? "°" : ""), 2, map.latLngToContainerPoint([y, w]).y,
            "y");
    }
  }
  map.on("moveend zoomend resize", drawGrid);
  drawGrid();

  // The current: an arrow per lattice node, length (in metres on the ground) and colour by
  // speed, so arrows keep their meaning when zoomed. A current that changes in time has
  // frames (the lattice at a few times): the time slider redraws the arrows at its time,
  // linear between the two frames around it, as the field itself is between its times.
  var f = data.field, arrows = [], fg = null, cell = 0;
  var varying = !!(f && f.frames && f.frames.length > 1);
  function drawCurrent(u, v) {
    var span = f.speed_max - f.speed_min;
    f.points.forEach(function (p, i) {
      var s = Math.hypot(u[i], v[i]), line = arrows[i];
      if (!(s > 0)) {  // slack water: no arrow
        if (line && fg.hasLayer(line)) { fg.removeLayer(line); }
        return;
      }
      var len = 0.85 * cell * (f.speed_max > 0 ? s / f.speed_max : 0);
      var ux = u[i] / s, uy = v[i] / s, h = 0.35 * len;
      function at(along, side) {  // metres along the arrow and to its left -> map point
        return ll([p[0] + (ux * along - uy * side) / perUnit[0],
                   p[1] + (uy * along + ux * side) / perUnit[1]]);
      }
      var tip = at(len / 2, 0);
      var shape = [[at(-len / 2, 0), tip],
                   [at(len / 2 - h, 0.5 * h), tip, at(len / 2 - h, -0.5 * h)]];
      var colour = viridis(span > 0 ? (s - f.speed_min) / span : 0.5);
      if (!line) {
        arrows[i] = L.polyline(shape, { pane: "field", color: colour, weight: 1.6, opacity: 1,
                                        interactive: false, className: "current-arrow" }).addTo(fg);
        return;
      }
      line.setLatLngs(shape);
      line.setStyle({ color: colour });
      if (!fg.hasLayer(line)) { fg.addLayer(line); }
    });
  }
  function currentAt(t) {
    // The frames' current at t: linear between the two frames around it, held outside.
    var times = f.times, k = 0;
    while (k < times.length - 1 && times[k + 1] <= t) { k++; }
    var a = f.frames[k];
    if (k === times.length - 1 || t <= times[0]) { return [a.u, a.v]; }
    var b = f.frames[k + 1], w = (t - times[k]) / (times[k + 1] - times[k]);
    var mix = function (x, y) { return x.map(function (xi, i) { return xi + w * (y[i] - xi); }); };
    return [mix(a.u, b.u), mix(a.v, b.v)];
  }
  if (f) {
    fg = L.layerGroup().addTo(map);
    cell = Math.min(Math.abs(f.spacing[0]) * perUnit[0], Math.abs(f.spacing[1]) * perUnit[1]);
    drawCurrent(f.u, f.v);
  }

  // Dataset land and obstacles: each polygon's rings together, so holes stay open.
  data.land.forEach(function (rings) {
    L.polygon(rings.map(function (r) { return r.map(ll); }),
              { pane: "land", color: "#a89a6e", weight: 0.8, fillColor: colours.land,
                fillOpacity: 1, interactive: false, className: "land" }).addTo(map);
  });
  data.obstacles.forEach(function (rings) {
    L.polygon(rings.map(function (r) { return r.map(ll); }),
              { pane: "obstacles", color: "#4d4d4d", weight: 1, fillColor: colours.obstacle,
                fillOpacity: 0.85, interactive: false, className: "obstacle" }).addTo(map);
  });

  // Routes: the planned path, arrowheads along it (screen-sized, pointing along the path),
  // the start as a square with the vehicle's id.
  var groups = {}, lines = {}, rows = {};
  var diagonal = Math.hypot((e[2] - e[0]) * perUnit[0], (e[3] - e[1]) * perUnit[1]);
  function arrowheads(coords, colour, group) {
    var step = diagonal / ARROWS_PER_DIAGONAL, next = step / 2, walked = 0;
    for (var i = 1; i < coords.length; i++) {
      var a = coords[i - 1], b = coords[i];
      var dx = (b[0] - a[0]) * perUnit[0], dy = (b[1] - a[1]) * perUnit[1];
      var len = Math.hypot(dx, dy);
      while (len > 0 && walked + len >= next) {
        var t = (next - walked) / len;
        var head = document.createElement("div");
        head.className = "arrowhead";
        head.style.borderLeftColor = colour;
        // Web Mercator is conformal: the angle on the ground is the angle on screen.
        head.style.transform = "rotate(" + (-Math.atan2(dy, dx) * 180 / Math.PI) + "deg)";
        L.marker(ll([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]),
                 { icon: L.divIcon({ html: head, className: "arrowhead-icon",
                                     iconSize: [12, 12] }),
                   interactive: false, keyboard: false }).addTo(group);
        next += step;
      }
      walked += len;
    }
  }
  function etaText(r) {
    return r.vehicle + " (" + r.capability + "): " + (r.stops.length ? r.stops.map(function (s) {
      return s.target + " at " + clock(s.eta);
    }).join(", ") : "idle");
  }
  data.routes.forEach(function (r) {
    var group = L.featureGroup().addTo(map);
    groups[r.vehicle] = group;
    if (r.coordinates.length > 1) {
      lines[r.vehicle] = L.polyline(r.coordinates.map(ll),
        { pane: "routes", color: r.colour, weight: 2.6, opacity: 1, lineJoin: "round",
          className: "route" }).addTo(group);
      arrowheads(r.coordinates, r.colour, group);
    }
    var square = document.createElement("div");
    square.className = "vehicle-start";
    square.style.background = r.colour;
    var label = document.createElement("span");
    label.className = "vehicle-label";
    label.textContent = r.vehicle;
    label.style.color = r.colour;
    square.appendChild(label);
    L.marker(ll(r.coordinates[0]), { icon: L.divIcon({ html: square, className: "vehicle-icon",
                                                       iconSize: [11, 11] }),
                                     title: etaText(r), keyboard: false }).addTo(group);
    group.bindTooltip(text(etaText(r)), { sticky: true, className: "eta-tip" });
    group.on("mouseover", function () { select(r.vehicle); });
    group.on("click", function () { select(r.vehicle, true); });
  });

  // Targets: a ring and "id demands"; skipped optional targets hollow, dashed and greyed.
  data.targets.forEach(function (t) {
    var by = Object.keys(t.visited_by).map(function (c) { return c + ": " + t.visited_by[c]; });
    L.circleMarker(ll(t.position), t.skipped
      ? { radius: 5, color: "#777", weight: 1.5, dashArray: "2 2", fillColor: "#fff",
          fillOpacity: 0.6, className: "target skipped" }
      : { radius: 5, color: "#000", weight: 1.5, fillColor: "#fff", fillOpacity: 1,
          className: "target" })
      .bindTooltip(text(t.id + " " + t.demands.join("·") + (t.skipped ? " (skipped)" : "")),
                   { permanent: true, direction: "right", offset: [6, 0],
                     className: "target-label" + (t.skipped ? " skipped" : "") })
      .addTo(map)
      .on("click", function () {
        L.popup().setLatLng(ll(t.position)).setContent(
          html("div", t.id + " demands " + t.demands.join(", ") +
               (by.length ? "; visited by " + by.join(", ") : "") +
               (t.skipped ? "; skipped (its prize is lost)" : ""))).openOn(map);
      });
  });
  // The legend: figures, vehicles (click or hover for ETAs), time, the current's scale, key.
  var legend = document.getElementById("legend"), Lg = data.legend;
  html("h1", data.name || "driftfleet job", legend);
  var figures = html("table", null, legend, "figures");
  var objective = Lg.objective_kind === "makespan" ? "makespan" : "total time";
  [["algorithm", Lg.algorithm + " (seed " + Lg.seed + ")"],
   ["objective", fixed(Lg.objective, 1) + " s (" + clock(Lg.objective) + ", " + objective + ")"],
   ["bound", fixed(Lg.lower_bound, 1) + " s (certified" +
             (Lg.bound_method ? ", " + Lg.bound_method : "") + ")"],
   ["q", fixed(Lg.q, 3) + (Lg.gap !== null && Lg.gap !== undefined
                           ? " (gap " + (100 * Lg.gap).toFixed(1) + " %" +
                             (Lg.optimal ? ", optimal" : "") + ")" : "")],
   ["makespan", Lg.makespan === null || Lg.makespan === undefined ? null : clock(Lg.makespan)],
   ["paper bound", fixed(Lg.paper_lower_bound, 1) + " s"],
   ["paper q", fixed(Lg.paper_q, 3)],
   ["skipped", data.skipped.length ? data.skipped.join(", ") +
               (Lg.prizes_lost ? " (prizes " + fixed(Lg.prizes_lost, 0) + " s)" : "") : null],
   ["start", Lg.start_time || null],
   ["frame", geo ? "EPSG:4326 (lon/lat)" : "local metres"]].forEach(function (row) {
    if (row[1] === null) { return; }
    var tr = html("tr", null, figures);
    html("td", row[0], tr); html("td", row[1], tr);
  });
  html("h2", "Vehicles", legend);
  html("div", "Hover over or click a route or a row for its ETAs.", legend, "hint");
  var vt = html("table", null, legend);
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
  function highlight(vehicle) {
    Object.keys(groups).forEach(function (v) {
      var on = vehicle === null || v === vehicle;
      if (lines[v]) { lines[v].setStyle({ opacity: on ? 1 : 0.15, weight: v === vehicle ? 4 : 2.6 }); }
      groups[v].eachLayer(function (layer) {
        if (layer.setOpacity) { layer.setOpacity(on ? 1 : 0.25); }
      });
      rows[v].className = "vehicle" + (v === vehicle ? " selected" : "");
    });
  }
  function select(vehicle, pin) {
    if (pinned && !pin) { return; }
    pinned = pin ? (pinned === vehicle ? null : vehicle) : pinned;
    highlight(vehicle);
    var r = data.routes.filter(function (x) { return x.vehicle === vehicle; })[0];
    etas.textContent = "";
    html("div", r.vehicle + " (" + r.capability + ", " + r.speed + " m/s)" +
         (pinned ? ", pinned: click again to release" : ""), etas);
    var table = html("table", null, etas);
    r.stops.forEach(function (s) {
      var tr = html("tr", null, table);
      html("td", s.target, tr); html("td", clock(s.eta), tr, "num");
      html("td", fixed(s.eta, 0) + " s", tr, "num");
    });
    if (!r.stops.length) { html("div", "idle", etas, "hint"); }
    var u = r.stops.length ? utc(r.stops[r.stops.length - 1].eta) : null;
    if (u) { html("div", "last arrival " + u, etas, "hint"); }
  }
  map.getContainer().addEventListener("mouseleave", function () {
    if (!pinned) { highlight(null); }
  });

  // Time: where every vehicle is t seconds after the start, along its track (its waypoints
  // at their ETAs and its stays at targets; workers/outputs/map_time.py builds it), and the
  // current then when it changes in time.
  function positionAt(track, t) {
    // Linear between the last entry at or before t and the next; held outside the track.
    var times = track.times, pts = track.points, k = -1;
    while (k < times.length - 1 && times[k + 1] <= t) { k++; }
    if (k < 0) { return pts[0]; }
    if (k === times.length - 1) { return pts[k]; }
    var w = (t - times[k]) / (times[k + 1] - times[k]), a = pts[k], b = pts[k + 1];
    return [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])];
  }
  var timed = data.routes.filter(function (r) { return r.track && r.coordinates.length > 1; });
  if (timed.length || varying) {
    html("h2", "Time", legend);
    var end = Math.max.apply(null, [0].concat(timed.map(function (r) {
      return r.track.times[r.track.times.length - 1];
    }), varying ? [f.times[f.times.length - 1]] : []));
    var slider = html("input", null, legend);
    slider.type = "range"; slider.id = "time"; slider.min = 0; slider.max = Math.ceil(end);
    slider.step = Math.max(1, Math.round(end / 1000)); slider.value = 0;
    slider.setAttribute("aria-label", "time after the mission start (s)");
    var now = html("div", null, legend, "hint");
    now.id = "time-now";
    var dots = {};
    timed.forEach(function (r) {
      dots[r.vehicle] = L.circleMarker(ll(r.coordinates[0]),
        { radius: 6, color: "#000", weight: 1.5, fillColor: r.colour, fillOpacity: 1,
          className: "vehicle-now", interactive: false });
    });
    var place = function (t) {
      now.textContent = "t = " + when(t);
      timed.forEach(function (r) {
        dots[r.vehicle].setLatLng(ll(positionAt(r.track, t)));
        if (!map.hasLayer(dots[r.vehicle])) { dots[r.vehicle].addTo(map); }
      });
      if (varying) {
        var uv = currentAt(t);
        drawCurrent(uv[0], uv[1]);
      }
    };
    slider.addEventListener("input", function () { place(Number(slider.value)); });
    place(0);
  }

  html("h2", "Current", legend);
  if (f) {
    var bar = html("div", null, legend, "speed-bar");
    bar.style.background = "linear-gradient(to right, " +
      [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10].map(function (i) { return viridis(i / 10); }).join(", ") + ")";
    var ticks = html("div", null, legend, "speed-ticks");
    html("span", fixed(f.speed_min, 3), ticks); html("span", "speed (m/s)", ticks);
    html("span", fixed(f.speed_max, 3), ticks);
    if (varying) {
      var note = html("div", "Changes in time: drawn at the slider's time (" + f.frames.length +
                      " frames from " + clock(f.times[0]) + " to " +
                      clock(f.times[f.times.length - 1]) + ", linear between).", legend, "hint");
      note.id = "current-frames";
    }
  } else {
    html("div", data.field_note || "none", legend, "hint");
  }
  html("h2", "Key", legend);
  var key = html("div", null, legend, "key");
  [["key-target", "target: id and demands"], ["key-skipped", "skipped target"],
   ["key-vehicle", "vehicle start"], ["key-obstacle", "obstacle"],
   ["key-land", "land (dataset)" + (data.land_is === "still" ? ", crossed as still water" : "")]]
    .forEach(function (k) {
      if (k[0] === "key-land" && !data.land.length) { return; }
      if (k[0] === "key-skipped" && !data.skipped.length) { return; }
      var row = html("div", null, key);
      var sw = html("span", null, row, "key-swatch " + k[0]);
      if (k[0] === "key-land") { sw.style.background = colours.land; }
      if (k[0] === "key-obstacle") { sw.style.background = colours.obstacle; }
      html("span", k[1], row);
    });

  // A link can open the map with one vehicle's ETAs shown: .../map#vehicle=V3. A malformed
  // hash (bad %-escape, unknown vehicle) just selects nothing.
  function fromHash() {
    var match = /^#vehicle=(.*)$/.exec(location.hash);
    if (!match) { return; }
    var wanted;
    try { wanted = decodeURIComponent(match[1]); } catch (err) { return; }
    if (Object.prototype.hasOwnProperty.call(groups, wanted)) {
      pinned = null;
      select(wanted, true);
    }
  }
  fromHash();
  window.addEventListener("hashchange", fromHash);
  window.driftfleetMap = map;  // for tests and for the console
  document.body.setAttribute("data-rendered", "true");
})();
