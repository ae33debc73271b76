// unisphere viewer: draws what the library computed (points, exact Voronoi cells, per-point
// values) with plain WebGL2. No network, no libraries. URL fragment options (for tests and
// links): #selftest, bare, flat, view=x,y,z, colour=degree|energy|spacing, points=0|1,
// cells=0|1, edges=0|1, defects=0|1, zoom=z, drag=dx,dy (a scripted drag in CSS pixels).
(function () {
  'use strict';
  var T0 = performance.now();
  function $(id) { return document.getElementById(id); }
  var meta = JSON.parse($('usv-meta').textContent);
  var opts = (function () {
    var o = {};
    location.hash.replace(/^#/, '').split('&').forEach(function (part) {
      if (!part) return;
      var kv = part.split('=');
      o[decodeURIComponent(kv[0])] = kv.length > 1 ? decodeURIComponent(kv[1]) : '1';
    });
    return o;
  })();
  var flag = function (name, dflt) { return name in opts ? opts[name] !== '0' : dflt; };
  if (flag('bare', false)) document.body.classList.add('usv-bare');

  // Large N: a million dots at a few pixels each cover the sphere in black, so above
  // meta.points_up_to the points start off (the toggle brings them back) and the sphere shows
  // its cells, the defects drawn as marks wherever cells are too small to see (MARK_BELOW_PX).
  var maxN = Math.max.apply(null, meta.panels.map(function (pm) { return pm.n; }));
  var pointsUpTo = meta.points_up_to || Infinity;
  var state = {
    points: flag('points', maxN <= pointsUpTo),
    cells: flag('cells', true),
    defects: flag('defects', false),
    edges: flag('edges', true),
    colour: opts.colour || opts.color || meta.colour,
    flat: flag('flat', false),
    zoom: Number(opts.zoom) || 1,
    rot: null,
  };
  var BORDER = [70, 70, 70];
  // Below this mean spacing (CSS pixels) cells cannot be told apart: their edges would turn the
  // sphere grey, so they are left out, and each defect (k ≠ 6) is drawn as a round mark of
  // at least MARK_PX across in its cell's colour. Zooming in brings the cells back.
  var MARK_BELOW_PX = 4, MARK_PX = 3;
  var BACKGROUND = [232, 234, 238];

  // ---- the first view: the same basis as `plot voronoi` (right = ref × view, up = view × right)
  function normalize(v) { var l = Math.hypot(v[0], v[1], v[2]); return [v[0] / l, v[1] / l, v[2] / l]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function firstRotation() {
    var v = normalize((opts.view || '0.30,-0.89,0.34').split(',').map(Number));
    var ref = Math.abs(v[2]) < 0.9 ? [0, 0, 1] : [0, 1, 0];
    var right = normalize(cross(ref, v));
    var up = cross(v, right);
    return [right, up, v]; // rows: world → camera
  }
  state.rot = firstRotation();

  // ---- data
  function decode(b64) {
    var s = atob(b64), n = s.length, u = new Uint8Array(n);
    for (var i = 0; i < n; i++) u[i] = s.charCodeAt(i);
    return u.buffer;
  }
  var panels = meta.panels.map(function (pm, k) {
    var buf = decode($('blob' + k).textContent);
    var L = pm.layout;
    var f32 = function (name) { return new Float32Array(buf, L[name][0], L[name][1]); };
    var u32 = function (name) { return new Uint32Array(buf, L[name][0], L[name][1]); };
    var p = {
      meta: pm, n: pm.n, buf: buf,
      pos: f32('points'),
      degree: new Uint8Array(buf, L.degree[0], L.degree[1]),
      spacing: f32('spacing'),
      energy: f32('energy'),
      cellPoints: u32('cell_points'),
      ringStart: u32('ring_start'),
      ring: u32('ring'),
      vertices: f32('vertices'),
      defectCells: L.defect_cells,
    };
    p.counts = {};
    for (var i = 0; i < p.n; i++) p.counts[p.degree[i]] = (p.counts[p.degree[i]] || 0) + 1;
    return p;
  });

  function colourOf(p, i, mode) {
    if (mode === 'degree') {
      return meta.palette[p.degree[i]] || meta.other;
    }
    var v = mode === 'energy' ? p.energy[i] : p.spacing[i];
    var s = meta[mode];
    var t = (v - s.lo) / (s.hi - s.lo);
    var j = Math.max(0, Math.min(255, Math.round(255 * t)));
    return meta.lut[j] || meta.lut[0];
  }

  // ---- WebGL
  var VS = '#version 300 es\n' +
    'in vec3 aPos; in vec4 aCol;\n' +
    'uniform mat3 uRot; uniform vec2 uScale; uniform float uFlat; uniform float uLift; uniform float uSize; uniform float uFront;\n' +
    'out vec4 vCol; out vec3 vCam;\n' +
    'void main() {\n' +
    '  vec3 c = uRot * (aPos * uLift);\n' +
    '  vCam = c / max(length(c), 1e-6);\n' +
    '  gl_Position = vec4(c.x * uScale.x, c.y * uScale.y, -0.4 * c.z, 1.0);\n' +
    // Points behind the limb would show through the silhouette: drop them.
    '  if (uFront > 0.5 && c.z < 0.0) gl_Position = vec4(2.0, 2.0, 2.0, 1.0);\n' +
    '  gl_PointSize = uSize;\n' +
    '  float shade = mix(0.8 + 0.2 * clamp(vCam.z, 0.0, 1.0), 1.0, uFlat);\n' +
    '  vCol = vec4(aCol.rgb * shade, aCol.a);\n' +
    '}\n';
  // A point is a small disc lying on the sphere: seen from the front it is round, towards the
  // limb it is squeezed along the radial direction by cos(angle) = vCam.z, so it never
  // reaches past the silhouette; fragments outside the sphere's disc (uDisc: centre and radius
  // in window pixels) are dropped as well.
  var FS = '#version 300 es\nprecision highp float;\nin vec4 vCol; in vec3 vCam; out vec4 outColour;\n' +
    'uniform float uFront; uniform vec3 uDisc;\n' +
    'void main() {\n' +
    '  if (uFront > 0.5) {\n' +
    '    vec2 d = vec2(gl_PointCoord.x - 0.5, 0.5 - gl_PointCoord.y);\n' +
    '    float rl = length(vCam.xy);\n' +
    '    vec2 e = rl > 1e-6 ? vCam.xy / rl : vec2(1.0, 0.0);\n' +
    '    float a = dot(d, e) / max(vCam.z, 0.05), b = dot(d, vec2(-e.y, e.x));\n' +
    '    if (a * a + b * b > 0.25) discard;\n' +
    '    if (length(gl_FragCoord.xy - uDisc.xy) > uDisc.z) discard;\n' +
    '  }\n' +
    '  outColour = vCol;\n' +
    '}\n';

  function compile(gl, type, src) {
    var s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error('shader: ' + gl.getShaderInfoLog(s));
    return s;
  }

  function icosphere(level) {
    var t = (1 + Math.sqrt(5)) / 2;
    var v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
      [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]].map(normalize);
    var f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
      [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11],
      [6, 2, 10], [8, 6, 7], [9, 8, 1]];
    for (var l = 0; l < level; l++) {
      var cache = {}, nf = [];
      var mid = function (a, b) {
        var key = a < b ? a + ',' + b : b + ',' + a;
        if (!(key in cache)) {
          cache[key] = v.length;
          v.push(normalize([(v[a][0] + v[b][0]) / 2, (v[a][1] + v[b][1]) / 2, (v[a][2] + v[b][2]) / 2]));
        }
        return cache[key];
      };
      f.forEach(function (tr) {
        var a = mid(tr[0], tr[1]), b = mid(tr[1], tr[2]), c = mid(tr[2], tr[0]);
        nf.push([tr[0], a, c], [tr[1], b, a], [tr[2], c, b], [a, b, c]);
      });
      f = nf;
    }
    var out = new Float32Array(f.length * 9);
    f.forEach(function (tr, i) { for (var k = 0; k < 3; k++) out.set(v[tr[k]], 9 * i + 3 * k); });
    return out;
  }
  var SPHERE = icosphere(4);

  function dist2(A, i, B, j) {
    var dx = A[i] - B[j], dy = A[i + 1] - B[j + 1], dz = A[i + 2] - B[j + 2];
    return dx * dx + dy * dy + dz * dz;
  }

  // Cells as fans (point, corner k, corner k+1): exact corners, flat triangles. Defect cells
  // come first, so "defects only" draws a prefix.
  function buildCells(p) {
    var C = p.cellPoints.length, tris = 0, defectTris = 0;
    for (var c = 0; c < C; c++) {
      tris += p.ringStart[c + 1] - p.ringStart[c];
      if (c + 1 === p.defectCells) defectTris = tris;
    }
    var pos = new Float32Array(tris * 9), owner = new Uint32Array(tris), edges = new Float32Array(tris * 6);
    var V = p.vertices, P = p.pos, t = 0, minPlane = 1;
    for (c = 0; c < C; c++) {
      var i = p.cellPoints[c], s = p.ringStart[c], e = p.ringStart[c + 1], d = e - s;
      for (var k = 0; k < d; k++) {
        var a = 3 * p.ring[s + k], b = 3 * p.ring[s + (k + 1) % d];
        pos[9 * t] = P[3 * i]; pos[9 * t + 1] = P[3 * i + 1]; pos[9 * t + 2] = P[3 * i + 2];
        pos[9 * t + 3] = V[a]; pos[9 * t + 4] = V[a + 1]; pos[9 * t + 5] = V[a + 2];
        pos[9 * t + 6] = V[b]; pos[9 * t + 7] = V[b + 1]; pos[9 * t + 8] = V[b + 2];
        edges[6 * t] = V[a]; edges[6 * t + 1] = V[a + 1]; edges[6 * t + 2] = V[a + 2];
        edges[6 * t + 3] = V[b]; edges[6 * t + 4] = V[b + 1]; edges[6 * t + 5] = V[b + 2];
        // How deep the flat triangle dips below the sphere (for the background sphere): with
        // unit corners v_k, |Σ w_k v_k|² = 1 − Σ_{k<l} w_k w_l |v_k − v_l|² ≥ 1 − L²/3, L the
        // longest side. (A bound through the triangle's plane breaks on near-degenerate
        // slivers, whose rounded normal points anywhere.)
        var L2 = Math.max(dist2(P, 3 * i, V, a), dist2(P, 3 * i, V, b), dist2(V, a, V, b));
        var h = Math.sqrt(Math.max(0, 1 - L2 / 3));
        if (h < minPlane) minPlane = h;
        owner[t++] = i;
      }
    }
    if (C === p.defectCells) defectTris = tris;
    if (p.defectCells === 0) defectTris = 0;
    p.cellTris = tris; p.defectTris = defectTris; p.owner = owner;
    p.bgRadius = Math.min(0.999, minPlane - 1e-3);
    return { pos: pos, edges: edges };
  }

  function setupPanel(p, k) {
    var box = document.createElement('div');
    box.className = 'usv-panel';
    var h = document.createElement('h3');
    h.textContent = p.meta.title;
    var canvas = document.createElement('canvas');
    canvas.id = 'usv-canvas' + k;
    var legend = document.createElement('ul');
    legend.className = 'usv-legend';
    legend.id = 'usv-legend' + k;
    var key = document.createElement('div');
    key.className = 'usv-key';
    box.appendChild(h); box.appendChild(canvas); box.appendChild(legend); box.appendChild(key);
    $('usv-panels').appendChild(box);
    p.canvas = canvas; p.legend = legend; p.key = key;
    var gl = canvas.getContext('webgl2', { antialias: !state.flat, preserveDrawingBuffer: true, alpha: false });
    if (!gl) throw new Error('this browser has no WebGL2');
    p.gl = gl;
    var prog = gl.createProgram();
    gl.attachShader(prog, compile(gl, gl.VERTEX_SHADER, VS));
    gl.attachShader(prog, compile(gl, gl.FRAGMENT_SHADER, FS));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error('link: ' + gl.getProgramInfoLog(prog));
    p.prog = prog;
    p.aPos = gl.getAttribLocation(prog, 'aPos');
    p.aCol = gl.getAttribLocation(prog, 'aCol');
    p.u = {};
    ['uRot', 'uScale', 'uFlat', 'uLift', 'uSize', 'uFront', 'uDisc'].forEach(function (n) { p.u[n] = gl.getUniformLocation(prog, n); });
    var geo = buildCells(p);
    var buffer = function (data) {
      var b = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, b);
      gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
      return b;
    };
    p.cellPos = buffer(geo.pos);
    p.edgePos = buffer(geo.edges);
    p.cellCol = gl.createBuffer();
    p.spherePos = buffer(SPHERE);
    // Points, defects first.
    var order = new Uint32Array(p.n), nd = 0;
    for (var i = 0; i < p.n; i++) if (p.degree[i] !== 6) order[nd++] = i;
    var m = nd;
    for (i = 0; i < p.n; i++) if (p.degree[i] === 6) order[m++] = i;
    p.order = order; p.defectPoints = nd;
    var pp = new Float32Array(3 * p.n);
    for (i = 0; i < p.n; i++) pp.set(p.pos.subarray(3 * order[i], 3 * order[i] + 3), 3 * i);
    p.pointPos = buffer(pp);
    p.pointCol = gl.createBuffer();
    buildGrid(p);
    recolour(p);
  }

  function recolour(p) {
    var gl = p.gl, mode = state.colour;
    var cols = new Uint8Array(p.cellTris * 12);
    for (var t = 0; t < p.cellTris; t++) {
      var c = colourOf(p, p.owner[t], mode);
      for (var v = 0; v < 3; v++) {
        cols[12 * t + 4 * v] = c[0]; cols[12 * t + 4 * v + 1] = c[1]; cols[12 * t + 4 * v + 2] = c[2]; cols[12 * t + 4 * v + 3] = 255;
      }
    }
    gl.bindBuffer(gl.ARRAY_BUFFER, p.cellCol);
    gl.bufferData(gl.ARRAY_BUFFER, cols, gl.STATIC_DRAW);
    var pc = new Uint8Array(4 * p.n);
    for (var i = 0; i < p.n; i++) {
      var q = colourOf(p, p.order[i], mode);
      pc[4 * i] = q[0]; pc[4 * i + 1] = q[1]; pc[4 * i + 2] = q[2]; pc[4 * i + 3] = 255;
    }
    gl.bindBuffer(gl.ARRAY_BUFFER, p.pointCol);
    gl.bufferData(gl.ARRAY_BUFFER, pc, gl.STATIC_DRAW);
    legendOf(p);
  }

  function swatch(rgb) {
    var s = document.createElement('span');
    s.className = 'usv-sw';
    s.style.background = 'rgb(' + rgb.join(',') + ')';
    return s;
  }

  function legendOf(p) {
    var ul = p.legend, key = p.key;
    ul.textContent = '';
    key.textContent = '';
    var head = document.createElement('li');
    var defects = p.n - (p.counts[6] || 0);
    head.textContent = 'N = ' + p.n + ' · ' + defects + ' defects';
    ul.appendChild(head);
    Object.keys(p.counts).map(Number).sort(function (a, b) { return a - b; }).forEach(function (k) {
      var li = document.createElement('li');
      li.dataset.k = k;
      li.dataset.count = p.counts[k];
      li.appendChild(swatch(meta.palette[k] || meta.other));
      li.appendChild(document.createTextNode(k + ' neighbours: ' + p.counts[k]));
      ul.appendChild(li);
    });
    if (state.colour !== 'degree') {
      var s = meta[state.colour];
      var title = document.createElement('div');
      title.className = 'usv-bar-title';
      title.textContent = s.label + (state.colour === 'energy' ? ' (' + p.meta.energy + ')' : '') +
        '; clipped at the 1st and 99th percentiles of all panels';
      var bar = document.createElement('div');
      bar.className = 'usv-bar-colour';
      var stops = [];
      for (var j = 0; j <= 10; j++) stops.push('rgb(' + meta.lut[Math.round(25.5 * j)].join(',') + ')');
      bar.style.background = 'linear-gradient(to right,' + stops.join(',') + ')';
      var labels = document.createElement('div');
      labels.className = 'usv-bar-labels';
      [s.lo, (s.lo + s.hi) / 2, s.hi].forEach(function (v) {
        var sp = document.createElement('span');
        sp.textContent = v.toPrecision(4);
        labels.appendChild(sp);
      });
      key.appendChild(title); key.appendChild(bar); key.appendChild(labels);
    }
  }

  function layout() {
    var bare = document.body.classList.contains('usv-bare');
    var np = panels.length;
    var cssW, cssH;
    if (bare) {
      cssW = Math.floor(window.innerWidth / np);
      cssH = window.innerHeight;
    } else {
      cssW = Math.max(240, Math.min(640, Math.floor((window.innerWidth - 24 - 12 * (np - 1)) / np)));
      cssH = cssW;
    }
    var dpr = window.devicePixelRatio || 1;
    panels.forEach(function (p) {
      p.canvas.style.width = cssW + 'px';
      p.canvas.style.height = cssH + 'px';
      p.canvas.width = Math.round(cssW * dpr);
      p.canvas.height = Math.round(cssH * dpr);
    });
  }

  // Sphere radius in device pixels at zoom 1: the same disc as `plot voronoi` (one pixel margin).
  function radiusPx(p) { return Math.max(0.5, Math.min(p.canvas.width, p.canvas.height) / 2 - 1); }

  function draw(p) {
    var gl = p.gl, W = p.canvas.width, H = p.canvas.height;
    gl.viewport(0, 0, W, H);
    gl.clearColor(1, 1, 1, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LEQUAL);
    gl.useProgram(p.prog);
    var R = state.rot;
    // Column-major: column k holds (R[0][k], R[1][k], R[2][k]).
    gl.uniformMatrix3fv(p.u.uRot, false, [R[0][0], R[1][0], R[2][0], R[0][1], R[1][1], R[2][1], R[0][2], R[1][2], R[2][2]]);
    var r = radiusPx(p) * state.zoom;
    gl.uniform2f(p.u.uScale, r / (W / 2), r / (H / 2));
    gl.uniform1f(p.u.uFlat, state.flat ? 1 : 0);
    gl.uniform1f(p.u.uFront, 0);
    var attr = function (posBuf, colBuf) {
      gl.bindBuffer(gl.ARRAY_BUFFER, posBuf);
      gl.enableVertexAttribArray(p.aPos);
      gl.vertexAttribPointer(p.aPos, 3, gl.FLOAT, false, 0, 0);
      if (colBuf) {
        gl.bindBuffer(gl.ARRAY_BUFFER, colBuf);
        gl.enableVertexAttribArray(p.aCol);
        gl.vertexAttribPointer(p.aCol, 4, gl.UNSIGNED_BYTE, true, 0, 0);
      } else {
        gl.disableVertexAttribArray(p.aCol);
      }
    };
    var constColour = function (c, a) { gl.vertexAttrib4f(p.aCol, c[0] / 255, c[1] / 255, c[2] / 255, a === undefined ? 1 : a); };
    var allCells = p.meta.cells === 'all';
    var cellCount = !state.cells ? 0 : (state.defects || !allCells ? p.defectTris : p.cellTris);
    // A plain sphere under whatever the cells leave uncovered.
    if (cellCount < p.cellTris || !allCells) {
      gl.uniform1f(p.u.uLift, Math.min(p.bgRadius, 0.999));
      attr(p.spherePos, null);
      constColour(BACKGROUND);
      gl.drawArrays(gl.TRIANGLES, 0, SPHERE.length / 3);
    }
    var dpr = window.devicePixelRatio || 1;
    var spacingPx = Math.sqrt(4 * Math.PI / p.n) * r;
    p.tiny = spacingPx < MARK_BELOW_PX * dpr;
    if (cellCount > 0) {
      gl.uniform1f(p.u.uLift, 1);
      attr(p.cellPos, p.cellCol);
      gl.drawArrays(gl.TRIANGLES, 0, 3 * cellCount);
      if (state.edges && !p.tiny) {
        gl.uniform1f(p.u.uLift, 1.0008);
        attr(p.edgePos, null);
        constColour(BORDER);
        gl.drawArrays(gl.LINES, 0, 2 * cellCount);
      }
    }
    gl.uniform3f(p.u.uDisc, W / 2, H / 2, r + 0.5);
    if (state.points) {
      gl.uniform1f(p.u.uLift, 1.003);
      var count = state.defects ? p.defectPoints : p.n;
      if (cellCount > 0) {
        // On cells: small dark dots (the cell already shows the colour).
        gl.uniform1f(p.u.uSize, Math.max(1.5 * dpr, Math.min(5 * dpr, 0.18 * spacingPx)));
        attr(p.pointPos, null);
        // Where the dots touch each other, opaque ones would paint the sphere black: there
        // they are translucent, so their density reads as a grey texture.
        constColour([30, 30, 30], p.tiny ? 0.3 : 1);
      } else {
        gl.uniform1f(p.u.uSize, Math.max(1.5 * dpr, Math.min(8 * dpr, 0.8 * spacingPx)));
        attr(p.pointPos, p.pointCol);
      }
      gl.uniform1f(p.u.uFront, 1);
      gl.enable(gl.BLEND);
      gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
      gl.drawArrays(gl.POINTS, 0, count);
      gl.disable(gl.BLEND);
      gl.uniform1f(p.u.uFront, 0);
    }
    if (cellCount > 0 && p.tiny && p.defectPoints > 0) {
      // Defect marks over the cells (and over the dots, if any), in the cells' colours.
      gl.uniform1f(p.u.uLift, 1.004);
      gl.uniform1f(p.u.uSize, Math.max(MARK_PX * dpr, spacingPx));
      attr(p.pointPos, p.pointCol);
      gl.uniform1f(p.u.uFront, 1);
      gl.drawArrays(gl.POINTS, 0, p.defectPoints);
      gl.uniform1f(p.u.uFront, 0);
    }
    var err = gl.getError();
    if (err !== gl.NO_ERROR) console.error('WebGL error ' + err + ' in panel ' + p.meta.title);
  }
  function drawAll() { panels.forEach(draw); hint(); }

  // What the current zoom does to the picture, in words (only when it changes something).
  var lastHint = null;
  function hint() {
    var tiny = panels.filter(function (p) { return p.tiny; }).map(function (p) { return p.meta.title; });
    var text = tiny.length === 0 ? '' : (panels.length > 1 ? tiny.join(', ') + ': a' : 'A') +
      't this zoom the cells are under ' + MARK_BELOW_PX + ' px across, so their edges are hidden and each defect ' +
      '(k \u2260 6) is drawn as a mark at least ' + MARK_PX + ' px wide in its colour; zoom in (wheel or pinch) to see the cells.';
    if (text !== lastHint) { $('usv-hint').textContent = text; lastHint = text; }
  }

  // ---- interaction (all panels share one rotation and zoom)
  function rotateBy(dx, dy, p) {
    var d = Math.hypot(dx, dy);
    if (d === 0) return;
    var angle = d / (radiusPx(p) * state.zoom / (window.devicePixelRatio || 1));
    var ax = dy / d, ay = dx / d;
    var c = Math.cos(angle), s = Math.sin(angle), C = 1 - c;
    // Rodrigues for the axis (ax, ay, 0) in camera coordinates.
    var M = [[c + ax * ax * C, ax * ay * C, ay * s],
      [ax * ay * C, c + ay * ay * C, -ax * s],
      [-ay * s, ax * s, c]];
    var R = state.rot, out = [[0, 0, 0], [0, 0, 0], [0, 0, 0]];
    for (var i = 0; i < 3; i++) for (var j = 0; j < 3; j++) out[i][j] = M[i][0] * R[0][j] + M[i][1] * R[1][j] + M[i][2] * R[2][j];
    // Keep it orthonormal over many drags.
    var r0 = normalize(out[0]), r2 = normalize(cross(r0, out[1])), r1 = cross(r2, r0);
    state.rot = [r0, r1, r2];
  }

  function pick(p, clientX, clientY) {
    var rect = p.canvas.getBoundingClientRect();
    var sx = p.canvas.width / rect.width, sy = p.canvas.height / rect.height;
    var px = (clientX - rect.left) * sx, py = (clientY - rect.top) * sy;
    var r = radiusPx(p) * state.zoom;
    var u = (px - p.canvas.width / 2) / r, w = (p.canvas.height / 2 - py) / r;
    var rr = u * u + w * w;
    if (rr > 1) return -1;
    var cam = [u, w, Math.sqrt(1 - rr)], R = state.rot;
    var q = [0, 1, 2].map(function (j) { return R[0][j] * cam[0] + R[1][j] * cam[1] + R[2][j] * cam[2]; });
    return nearest(p, q[0], q[1], q[2]);
  }

  // ---- the nearest point to a unit vector, through a grid of cubes of side h over the
  // sphere, hashed into 2^k buckets (counting sort, two flat arrays; hash collisions only
  // merge buckets). Every point within r·h of q lies in the (2r+1)³ cubes around q's, so a
  // nearest found at distance < r·h is the nearest: search r = 1, 2, … until it is.
  function buildGrid(p) {
    var t0 = performance.now(), n = p.n, P = p.pos;
    var h = 2 * Math.sqrt(4 * Math.PI / n);
    var bits = Math.max(4, Math.ceil(Math.log2(n)));
    var mask = (1 << bits) - 1;
    var key = new Uint32Array(n), start = new Uint32Array(mask + 2), items = new Uint32Array(n);
    for (var i = 0; i < n; i++) {
      var k = hashCube(Math.floor((P[3 * i] + 1) / h), Math.floor((P[3 * i + 1] + 1) / h), Math.floor((P[3 * i + 2] + 1) / h)) & mask;
      key[i] = k;
      start[k + 1]++;
    }
    for (k = 0; k <= mask; k++) start[k + 1] += start[k];
    var fill = start.slice(0, mask + 1);
    for (i = 0; i < n; i++) items[fill[key[i]]++] = i;
    p.grid = { h: h, mask: mask, start: start, items: items, side: Math.ceil(2 / h) + 1, buildMs: performance.now() - t0 };
  }
  function hashCube(x, y, z) { return (Math.imul(x, 73856093) ^ Math.imul(y, 19349663) ^ Math.imul(z, 83492791)) >>> 0; }

  function nearest(p, qx, qy, qz) {
    var g = p.grid, P = p.pos, h = g.h;
    var cx = Math.floor((qx + 1) / h), cy = Math.floor((qy + 1) / h), cz = Math.floor((qz + 1) / h);
    var best = -1, bd = Infinity, seen = {};
    for (var r = 1; ; r++) {
      if (r * h > 2.5 || (2 * r + 1) * (2 * r + 1) * (2 * r + 1) > 8 * p.n) return brute(p, qx, qy, qz);
      for (var x = cx - r; x <= cx + r; x++) {
        if (x < 0 || x >= g.side) continue;
        for (var y = cy - r; y <= cy + r; y++) {
          if (y < 0 || y >= g.side) continue;
          for (var z = cz - r; z <= cz + r; z++) {
            if (z < 0 || z >= g.side) continue;
            // Only the new shell of cubes (the inner ones were searched at r − 1).
            if (r > 1 && Math.abs(x - cx) < r && Math.abs(y - cy) < r && Math.abs(z - cz) < r) continue;
            var b = hashCube(x, y, z) & g.mask;
            // Colliding cubes share a bucket: search each bucket once.
            if (seen[b] === r) continue;
            seen[b] = r;
            for (var j = g.start[b], e = g.start[b + 1]; j < e; j++) {
              var i = g.items[j];
              var dx = P[3 * i] - qx, dy = P[3 * i + 1] - qy, dz = P[3 * i + 2] - qz;
              var dd = dx * dx + dy * dy + dz * dz;
              if (dd < bd || (dd === bd && i < best)) { bd = dd; best = i; }
            }
          }
        }
      }
      if (best >= 0 && Math.sqrt(bd) < r * h) return best;
    }
  }

  // The same answer by brute force (the fallback, and what the self-test checks against).
  function brute(p, qx, qy, qz) {
    var best = -1, bd = Infinity, P = p.pos;
    for (var i = 0; i < p.n; i++) {
      var dx = P[3 * i] - qx, dy = P[3 * i + 1] - qy, dz = P[3 * i + 2] - qz;
      var dd = dx * dx + dy * dy + dz * dz;
      if (dd < bd) { bd = dd; best = i; }
    }
    return best;
  }

  function describe(p, i) {
    if (i < 0) return '\u00a0';
    var spacing = Math.sqrt(4 * Math.PI / p.n);
    return p.meta.title + ': point #' + i + ' · ' + p.degree[i] + ' neighbours · nearest distance ' +
      (p.spacing[i] * spacing).toPrecision(5) + ' (' + p.spacing[i].toFixed(3) + ' mean spacings) · energy share ' +
      p.energy[i].toFixed(4);
  }

  function attach(p) {
    var c = p.canvas, pointers = {}, moved = 0, pinch = null;
    c.addEventListener('pointerdown', function (e) {
      // Synthetic (scripted) pointers cannot be captured; real ones can.
      try { c.setPointerCapture(e.pointerId); } catch (err) { /* not a live pointer */ }
      pointers[e.pointerId] = [e.clientX, e.clientY];
      moved = 0;
      c.classList.add('usv-dragging');
    });
    c.addEventListener('pointermove', function (e) {
      var ids = Object.keys(pointers);
      if (ids.length === 0) {
        $('usv-info').textContent = describe(p, pick(p, e.clientX, e.clientY));
        return;
      }
      var last = pointers[e.pointerId];
      if (!last) return;
      if (ids.length === 2) {
        var other = pointers[ids[0] == e.pointerId ? ids[1] : ids[0]];
        var d = Math.hypot(e.clientX - other[0], e.clientY - other[1]);
        if (pinch) state.zoom = Math.max(0.5, Math.min(50, state.zoom * d / pinch));
        pinch = d;
      } else {
        rotateBy(e.clientX - last[0], e.clientY - last[1], p);
      }
      moved += Math.abs(e.clientX - last[0]) + Math.abs(e.clientY - last[1]);
      pointers[e.pointerId] = [e.clientX, e.clientY];
      drawAll();
    });
    var up = function (e) {
      if (pointers[e.pointerId] && moved < 3) $('usv-info').textContent = describe(p, pick(p, e.clientX, e.clientY));
      delete pointers[e.pointerId];
      pinch = null;
      c.classList.remove('usv-dragging');
    };
    c.addEventListener('pointerup', up);
    c.addEventListener('pointercancel', up);
    c.addEventListener('wheel', function (e) {
      e.preventDefault();
      state.zoom = Math.max(0.5, Math.min(50, state.zoom * Math.exp(-0.0015 * e.deltaY)));
      drawAll();
    }, { passive: false });
    c.addEventListener('dblclick', reset);
  }

  function reset() {
    state.rot = firstRotation();
    state.zoom = 1;
    drawAll();
  }

  function controls() {
    var bind = function (id, key) {
      var el = $(id);
      el.checked = state[key];
      el.addEventListener('change', function () { state[key] = el.checked; drawAll(); });
    };
    bind('usv-points', 'points'); bind('usv-cells', 'cells'); bind('usv-defects', 'defects'); bind('usv-edges', 'edges');
    var sel = $('usv-colour');
    sel.value = state.colour;
    sel.addEventListener('change', function () {
      state.colour = sel.value;
      panels.forEach(recolour);
      drawAll();
    });
    $('usv-reset').addEventListener('click', reset);
    var notes = [];
    if (maxN > pointsUpTo && !('points' in opts)) {
      notes.push('N = ' + maxN + ' is above ' + pointsUpTo + ', so the points start off (so many dots would cover the ' +
        'sphere): tick \u201cpoints\u201d to draw them.');
    }
    panels.forEach(function (p) {
      if (p.meta.cells !== 'all') {
        notes.push(p.meta.title + ': N = ' + p.n + ' is above ' + meta.cells_up_to +
          ', so only the ' + p.defectCells + ' defect cells (k ≠ 6) are drawn; the points (when ticked) show all ' + p.n + '.');
      }
    });
    notes.forEach(function (t) {
      var d = document.createElement('div');
      d.textContent = t;
      $('usv-note').appendChild(d);
    });
  }

  function pixels(p) {
    var gl = p.gl, W = p.canvas.width, H = p.canvas.height, px = new Uint8Array(W * H * 4);
    gl.readPixels(0, 0, W, H, gl.RGBA, gl.UNSIGNED_BYTE, px);
    return px;
  }

  function fnv1a(bytes) {
    var h = 0x811c9dc5;
    for (var i = 0; i < bytes.length; i++) { h ^= bytes[i]; h = Math.imul(h, 0x01000193); }
    return h >>> 0;
  }

  function scriptedDrag(p, dx, dy) {
    var rect = p.canvas.getBoundingClientRect();
    var x = rect.left + rect.width / 2, y = rect.top + rect.height / 2;
    var ev = function (type, cx, cy) {
      p.canvas.dispatchEvent(new PointerEvent(type, { pointerId: 7, clientX: cx, clientY: cy, bubbles: true, isPrimary: true, pointerType: 'mouse', buttons: type === 'pointerup' ? 0 : 1 }));
    };
    ev('pointerdown', x, y);
    var steps = 8;
    for (var s = 1; s <= steps; s++) ev('pointermove', x + dx * s / steps, y + dy * s / steps);
    ev('pointerup', x + dx, y + dy);
  }

  function selftest() {
    var out = { errors: window.__usvErrors, panels: [], loadMs: LOAD_MS };
    panels.forEach(function (p) {
      var px = pixels(p), lit = 0;
      for (var i = 0; i < px.length; i += 4) if (px[i] !== 255 || px[i + 1] !== 255 || px[i + 2] !== 255) lit++;
      var legend = {};
      Array.prototype.forEach.call(p.legend.querySelectorAll('li[data-k]'), function (li) { legend[li.dataset.k] = Number(li.dataset.count); });
      var pb = new Uint8Array(p.buf, p.meta.layout.points[0], 12 * p.n);
      var sum = 0;
      for (i = 0; i < 3 * p.n; i++) sum += p.pos[i];
      out.panels.push({
        n: p.n, hash: fnv1a(pb), sum: sum, first: Array.from(p.pos.subarray(0, 3)),
        last: Array.from(p.pos.subarray(3 * p.n - 3, 3 * p.n)),
        counts: p.counts, legend: legend, cells: p.meta.cells, cellTris: p.cellTris, defectTris: p.defectTris,
        litFraction: lit / (px.length / 4), width: p.canvas.width, height: p.canvas.height,
      });
    });
    // Hover: the grid lookup must give brute force's point, for random directions (seeded).
    var seed = 12345, rnd = function () { seed = (Math.imul(seed, 1103515245) + 12345) >>> 0; return seed / 4294967296; };
    panels.forEach(function (p, k) {
      var qs = [], Q = 400;
      for (var t = 0; t < Q; t++) {
        var z = 2 * rnd() - 1, phi = 2 * Math.PI * rnd(), s = Math.sqrt(1 - z * z);
        qs.push([s * Math.cos(phi), s * Math.sin(phi), z]);
      }
      // And right at points, where ties and cube borders are.
      for (t = 0; t < 100; t++) { var i = Math.floor(rnd() * p.n); qs.push([p.pos[3 * i], p.pos[3 * i + 1], p.pos[3 * i + 2]]); }
      var t0 = performance.now(), got = qs.map(function (q) { return nearest(p, q[0], q[1], q[2]); });
      var gridMs = (performance.now() - t0) / qs.length;
      t0 = performance.now();
      var want = qs.slice(0, 50).map(function (q) { return brute(p, q[0], q[1], q[2]); });
      var bruteMs = (performance.now() - t0) / 50;
      var agree = 0;
      want.forEach(function (w, j) { if (w === got[j]) agree++; });
      // The rest against brute force too (not timed).
      for (var j = 50; j < qs.length; j++) if (brute(p, qs[j][0], qs[j][1], qs[j][2]) === got[j]) agree++;
      // One real hover through the page's handler, timed from the event to the text.
      var rect = p.canvas.getBoundingClientRect();
      t0 = performance.now();
      p.canvas.dispatchEvent(new PointerEvent('pointermove', { pointerId: 9, clientX: rect.left + rect.width * 0.4, clientY: rect.top + rect.height * 0.45, bubbles: true, pointerType: 'mouse' }));
      var hoverMs = performance.now() - t0;
      out.panels[k].pick = { gridBuildMs: p.grid.buildMs, queries: qs.length, agree: agree, gridMs: gridMs, bruteMs: bruteMs, hoverMs: hoverMs, info: $('usv-info').textContent };
    });
    out.state = { points: state.points, edges: state.edges, cells: state.cells, tiny: panels.map(function (p) { return !!p.tiny; }) };
    out.hint = $('usv-hint').textContent;
    out.note = $('usv-note').textContent;
    // A scripted drag through the real event handlers must change the picture.
    var p0 = panels[0], before = pixels(p0);
    var rotBefore = state.rot;
    scriptedDrag(p0, 80, 30);
    var after = pixels(p0), changed = 0;
    for (var i = 0; i < before.length; i += 4) if (before[i] !== after[i] || before[i + 1] !== after[i + 1] || before[i + 2] !== after[i + 2]) changed++;
    out.dragChanged = changed / (before.length / 4);
    out.dragRotated = JSON.stringify(rotBefore) !== JSON.stringify(state.rot);
    state.rot = rotBefore;
    drawAll();
    var gl = p0.gl;
    out.glError = gl.getError();
    out.errors = window.__usvErrors.slice();
    $('selftest').textContent = JSON.stringify(out);
    $('selftest').dataset.done = '1';
  }

  var LOAD_MS = 0;
  try {
    panels.forEach(setupPanel);
    layout();
    panels.forEach(attach);
    controls();
    if (opts.drag) {
      var dd = opts.drag.split(',').map(Number);
      drawAll();
      scriptedDrag(panels[0], dd[0], dd[1]);
    }
    drawAll();
    panels[0].gl.finish();
    LOAD_MS = performance.now();
    window.__usvLoadMs = LOAD_MS;
    window.__usvScriptMs = LOAD_MS - T0;
    window.addEventListener('resize', function () { layout(); drawAll(); });
    if ('selftest' in opts) selftest();
  } catch (e) {
    window.__usvErrors.push('error: ' + (e && e.message ? e.message : String(e)));
    $('usv-note').textContent = 'The viewer failed: ' + (e && e.message ? e.message : e);
    if ('selftest' in opts) $('selftest').textContent = JSON.stringify({ errors: window.__usvErrors, failed: true });
    throw e;
  }
})();
