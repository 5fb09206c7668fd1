// mmcal report: interactive point-cloud views.
//
// Needs the global THREE of three.js r111 and THREE.OrbitControls (examples/js, non-module),
// both inlined before this file, and report.js inlined before them (it runs the views on
// DOMContentLoaded and counts them for the checker).
//
// Every <div class="cloud-view" data-cloud="ID"> becomes a view of the cloud in
// <script type="application/json" id="ID">:
//   { "count": N,
//     "positions": base64 of little-endian Float32 x, y, z (N * 3), metres,
//     "rgb": base64 of Uint8 r, g, b (N * 3)            (optional),
//     "error_m": base64 of little-endian Float32 (N)     (optional; NaN = no reference),
//     "sigma_px": base64 of little-endian Float32 (N)    (optional; NaN = unknown),
//     "frame": "cloud", "units": "m",
//     "up": [0, 0, 1]                                    (optional; the axis drawn upwards) }
// Optional attributes of the div: data-height-px (canvas height, default from the width),
// data-point-size-px (initial point size, default 2), data-color-mode (initial colour mode:
// rgb, error or sigma; default the first whose field is present).
//
// A view renders on demand (a control change, an orbit step, a resize), never in a loop, with
// preserveDrawingBuffer so that a screenshot captures the canvas.
(function () {
  'use strict';

  // Viridis-like colour map: a few control points of matplotlib's viridis, interpolated
  // linearly in sRGB (the SVG colour bar's gradient interpolates the same way).
  var COLORMAP_RGB = [
    [68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37],
  ];
  var NO_VALUE_RGB = [150, 150, 150];  // a point whose value is NaN (no reference, unknown)
  var BACKGROUND = 0xf4f5f7;           // canvas clear colour (report.css's --view-bg)
  var SVG_NS = 'http://www.w3.org/2000/svg';

  // The colour modes; a mode whose field the cloud lacks is listed but disabled.
  var MODES = [
    {key: 'rgb', label: 'RGB', field: 'rgb'},
    {key: 'error', label: 'Error vs reference (mm)', field: 'error_m', to_display: 1000,
     units: 'mm', title: 'error vs reference'},
    {key: 'sigma', label: 'Sigma (px)', field: 'sigma_px', to_display: 1, units: 'px',
     title: 'sigma'},
  ];

  // Writes the colour of t in [0, 1] (clamped) as 0..1 floats into out[offset..offset + 2].
  function colormap(t, out, offset) {
    var x = Math.min(Math.max(t, 0), 1) * (COLORMAP_RGB.length - 1);
    var i = Math.min(Math.floor(x), COLORMAP_RGB.length - 2);
    var f = x - i, a = COLORMAP_RGB[i], b = COLORMAP_RGB[i + 1];
    for (var c = 0; c < 3; ++c) out[offset + c] = (a[c] + (b[c] - a[c]) * f) / 255;
  }

  function decodeBase64(text) {
    var binary = atob(text);
    var bytes = new Uint8Array(binary.length);
    for (var i = 0; i < binary.length; ++i) bytes[i] = binary.charCodeAt(i);
    return bytes;
  }

  var LITTLE_ENDIAN = new Uint8Array(new Uint32Array([1]).buffer)[0] === 1;

  // Little-endian Float32 values from bytes (a copy; DataView on a big-endian machine).
  function float32FromBytes(bytes) {
    if (LITTLE_ENDIAN) return new Float32Array(bytes.buffer, bytes.byteOffset, bytes.length / 4);
    var view = new DataView(bytes.buffer, bytes.byteOffset, bytes.length);
    var out = new Float32Array(bytes.length / 4);
    for (var i = 0; i < out.length; ++i) out[i] = view.getFloat32(4 * i, true);
    return out;
  }

  // Reads and checks the cloud in <script id="id">; throws an Error that says what is wrong.
  function readCloud(id) {
    var element = id ? document.getElementById(id) : null;
    if (!element) throw new Error('no <script type="application/json" id="' + id + '">');
    var json = JSON.parse(element.textContent);
    var count = json.count;
    if (!Number.isInteger(count) || count < 0) throw new Error('"count" must be an integer >= 0');
    // Decodes a base64 field of count * per_point values of bytes_per_value each.
    function field(name, per_point, bytes_per_value, required) {
      if (json[name] === undefined || json[name] === null) {
        if (required) throw new Error('"' + name + '" is missing');
        return null;
      }
      var bytes = decodeBase64(json[name]);
      var expected = count * per_point * bytes_per_value;
      if (bytes.length !== expected) {
        throw new Error('"' + name + '" has ' + bytes.length + ' bytes, expected ' + expected +
                        ' (count ' + count + ')');
      }
      return bytes_per_value === 4 ? float32FromBytes(bytes) : bytes;
    }
    var up = Array.isArray(json.up) && json.up.length === 3 ? json.up : [0, 0, 1];
    return {
      count: count,
      positions: field('positions', 3, 4, true),
      rgb: field('rgb', 3, 1, false),
      error_m: field('error_m', 1, 4, false),
      sigma_px: field('sigma_px', 1, 4, false),
      units: json.units || 'm',
      up: new THREE.Vector3(up[0], up[1], up[2]).normalize(),
    };
  }

  function webglAvailable() {
    try {
      var canvas = document.createElement('canvas');
      return !!(window.WebGLRenderingContext &&
                (canvas.getContext('webgl') || canvas.getContext('experimental-webgl')));
    } catch (e) {
      return false;
    }
  }

  function showMessage(div, text) {
    var p = document.createElement('p');
    p.className = 'cloud-message';
    p.textContent = text;
    div.appendChild(p);
  }

  // Finite-value range of values[i] * scale: the 1st to 99th percentile, so that a few outliers
  // do not squash the colours of the rest. Returns null when no value is finite.
  function displayRange(values, scale) {
    var finite = new Float32Array(values.length), n = 0;
    for (var i = 0; i < values.length; ++i) {
      if (Number.isFinite(values[i])) finite[n++] = values[i] * scale;
    }
    if (n === 0) return null;
    var sorted = finite.subarray(0, n).sort();
    var lo = sorted[Math.floor(0.01 * (n - 1))], hi = sorted[Math.ceil(0.99 * (n - 1))];
    if (!(hi > lo)) {  // a constant field: widen so that the bar has two labels
      var pad = Math.abs(lo) * 0.01 || 1e-3;
      lo -= pad;
      hi += pad;
    }
    return {lo: lo, hi: hi, clipped: sorted[0] < lo || sorted[n - 1] > hi};
  }

  // Tick label: 3 significant digits, no exponent for everyday magnitudes.
  function formatTick(value) {
    var a = Math.abs(value);
    if (a !== 0 && (a < 1e-3 || a >= 1e5)) return value.toExponential(2);
    return Number(value.toPrecision(3)).toString();
  }

  // An SVG colour bar: the gradient, ticks at min, middle and max, and the title with units.
  function makeColorBar(mode, range) {
    var width_px = 320, bar_top_px = 18, bar_height_px = 12, margin_px = 12;
    var svg = document.createElementNS(SVG_NS, 'svg');
    svg.setAttribute('class', 'colorbar');
    svg.setAttribute('width', String(width_px));
    svg.setAttribute('height', '48');
    svg.setAttribute('viewBox', '0 0 ' + width_px + ' 48');
    svg.setAttribute('role', 'img');
    var gradient_id = 'mmcal-colorbar-' + (makeColorBar.next_id = (makeColorBar.next_id || 0) + 1);
    var defs = document.createElementNS(SVG_NS, 'defs');
    var gradient = document.createElementNS(SVG_NS, 'linearGradient');
    gradient.setAttribute('id', gradient_id);
    COLORMAP_RGB.forEach(function (rgb, i) {
      var stop = document.createElementNS(SVG_NS, 'stop');
      stop.setAttribute('offset', String(i / (COLORMAP_RGB.length - 1)));
      stop.setAttribute('stop-color', 'rgb(' + rgb.join(',') + ')');
      gradient.appendChild(stop);
    });
    defs.appendChild(gradient);
    svg.appendChild(defs);
    function add(tag, attributes, text) {
      var e = document.createElementNS(SVG_NS, tag);
      Object.keys(attributes).forEach(function (k) { e.setAttribute(k, attributes[k]); });
      if (text !== undefined) e.textContent = text;
      svg.appendChild(e);
      return e;
    }
    var bar_width_px = width_px - 2 * margin_px;
    add('text', {x: margin_px, y: 12, class: 'colorbar-title'},
        mode.title + ' (' + mode.units + ')' +
        (range.clipped ? ', 1st to 99th percentile' : ''));
    add('rect', {x: margin_px, y: bar_top_px, width: bar_width_px, height: bar_height_px,
                 fill: 'url(#' + gradient_id + ')', stroke: '#666', 'stroke-width': 0.5});
    [0, 0.5, 1].forEach(function (t) {
      var x = margin_px + t * bar_width_px;
      var y = bar_top_px + bar_height_px;
      add('line', {x1: x, x2: x, y1: y, y2: y + 4, stroke: '#444', 'stroke-width': 1});
      var value = range.lo + t * (range.hi - range.lo);
      var anchor = t === 0 ? 'start' : t === 1 ? 'end' : 'middle';
      // Clipped ends read "<= lo" and ">= hi".
      var prefix = !range.clipped ? '' : t === 0 ? '\u2264 ' : t === 1 ? '\u2265 ' : '';
      add('text', {x: x, y: y + 15, 'text-anchor': anchor, class: 'colorbar-tick'},
          prefix + formatTick(value) + ' ' + mode.units);
    });
    return svg;
  }

  // One view: controls, canvas, colour bar.
  function CloudView(div, cloud) {
    this.div = div;
    this.cloud = cloud;
    this.pixel_ratio = window.devicePixelRatio || 1;
    this.point_size_px = Number(div.dataset.pointSizePx) || 2;
    this.render_pending = false;
    this.buildControls();

    this.renderer = new THREE.WebGLRenderer({antialias: false, preserveDrawingBuffer: true});
    this.renderer.setPixelRatio(this.pixel_ratio);
    this.renderer.setClearColor(BACKGROUND, 1);
    this.canvas = this.renderer.domElement;
    this.canvas.className = 'cloud-canvas';
    this.canvas.tabIndex = 0;  // focusable, so that OrbitControls' arrow keys pan it
    div.appendChild(this.canvas);
    this.legend = document.createElement('div');
    this.legend.className = 'cloud-legend';
    div.appendChild(this.legend);

    var geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(cloud.positions, 3));
    this.colors = new Float32Array(cloud.count * 3);
    this.color_attribute = new THREE.BufferAttribute(this.colors, 3);
    geometry.setAttribute('color', this.color_attribute);
    this.material = new THREE.PointsMaterial({
      size: this.point_size_px * this.pixel_ratio, sizeAttenuation: false,
      vertexColors: THREE.VertexColors,
    });
    this.points = new THREE.Points(geometry, this.material);
    // Culling needs a bounding sphere; the camera is fitted to the cloud anyway.
    this.points.frustumCulled = false;
    this.scene = new THREE.Scene();
    this.scene.add(this.points);

    this.camera = new THREE.PerspectiveCamera(40, 2, 0.01, 1000);
    this.camera.up.copy(cloud.up);
    this.controls = new THREE.OrbitControls(this.camera, this.canvas);
    this.controls.enableDamping = false;  // damping would need an animation loop
    this.controls.addEventListener('change', this.requestRender.bind(this));

    this.bounds = this.computeBounds();
    this.resize();
    this.fitCamera();
    this.setMode(this.mode_select.value);
    // The first frame now, not at the next animation frame: a headless screenshot may come
    // before that (renders before this point are skipped, the camera was not fitted yet).
    this.constructed = true;
    this.renderNow();
    var self = this;
    if (typeof ResizeObserver !== 'undefined') {
      new ResizeObserver(function () { self.resize(); }).observe(div);
    } else {
      window.addEventListener('resize', function () { self.resize(); });
    }
  }

  CloudView.prototype.buildControls = function () {
    var self = this, cloud = this.cloud;
    var bar = document.createElement('div');
    bar.className = 'cloud-controls';

    var mode_label = document.createElement('label');
    mode_label.textContent = 'Colour ';
    this.mode_select = document.createElement('select');
    var first_available = null;
    MODES.forEach(function (mode) {
      var option = document.createElement('option');
      option.value = mode.key;
      option.textContent = mode.label;
      option.disabled = !cloud[mode.field];
      if (option.disabled) option.textContent += ' (not in this run)';
      else if (!first_available) first_available = mode.key;
      self.mode_select.appendChild(option);
    });
    // data-color-mode picks the initial mode when its field is present.
    var wanted = MODES.filter(function (m) {
      return m.key === self.div.dataset.colorMode && cloud[m.field];
    })[0];
    this.mode_select.value = wanted ? wanted.key : first_available || 'none';
    this.mode_select.addEventListener('change', function () { self.setMode(this.value); });
    mode_label.appendChild(this.mode_select);
    bar.appendChild(mode_label);

    var size_label = document.createElement('label');
    size_label.textContent = 'Point size ';
    var slider = document.createElement('input');
    slider.type = 'range';
    slider.min = '1';
    slider.max = '8';
    slider.step = '0.5';
    slider.value = String(this.point_size_px);
    var size_out = document.createElement('output');
    size_out.textContent = this.point_size_px + ' px';
    slider.addEventListener('input', function () {
      self.point_size_px = Number(this.value);
      size_out.textContent = self.point_size_px + ' px';
      self.material.size = self.point_size_px * self.pixel_ratio;
      self.requestRender();
    });
    size_label.appendChild(slider);
    size_label.appendChild(size_out);
    bar.appendChild(size_label);

    var reset = document.createElement('button');
    reset.type = 'button';
    reset.textContent = 'Reset view';
    reset.addEventListener('click', function () { self.fitCamera(); });
    bar.appendChild(reset);

    var count = document.createElement('span');
    count.className = 'cloud-count';
    count.textContent = cloud.count.toLocaleString('en-US') + ' points';
    bar.appendChild(count);
    this.div.appendChild(bar);
  };

  // Axis-aligned bounds of the finite points (metres).
  CloudView.prototype.computeBounds = function () {
    var box = new THREE.Box3(), p = new THREE.Vector3(), xyz = this.cloud.positions;
    for (var i = 0; i < this.cloud.count; ++i) {
      var x = xyz[3 * i], y = xyz[3 * i + 1], z = xyz[3 * i + 2];
      if (Number.isFinite(x) && Number.isFinite(y) && Number.isFinite(z)) {
        box.expandByPoint(p.set(x, y, z));
      }
    }
    if (box.isEmpty()) box.set(new THREE.Vector3(-1, -1, -1), new THREE.Vector3(1, 1, 1));
    return box;
  };

  // Looks at the bounding box's centre from an oblique direction, far enough that its bounding
  // sphere fits the narrower field of view.
  CloudView.prototype.fitCamera = function () {
    var center = this.bounds.getCenter(new THREE.Vector3());
    var radius_m = Math.max(this.bounds.getSize(new THREE.Vector3()).length() / 2, 1e-3);
    var vertical_rad = this.camera.fov * Math.PI / 180 / 2;
    var horizontal_rad = Math.atan(Math.tan(vertical_rad) * this.camera.aspect);
    var half_fov_rad = Math.min(vertical_rad, horizontal_rad);
    // The sphere round a box is loose: 0.9 of its fitting distance still shows the whole box
    // from the oblique directions used here.
    var distance_m = radius_m / Math.sin(half_fov_rad) * 0.9;
    // Oblique view: from the side and above, relative to the cloud's up axis.
    var up = this.cloud.up;
    var side = Math.abs(up.x) < 0.9 ? new THREE.Vector3(1, 0, 0) : new THREE.Vector3(0, 1, 0);
    side.sub(up.clone().multiplyScalar(side.dot(up))).normalize();
    var across = new THREE.Vector3().crossVectors(up, side);
    var direction = side.multiplyScalar(-0.6).add(across.multiplyScalar(-0.6))
                        .add(up.clone().multiplyScalar(0.5)).normalize();
    this.camera.position.copy(center).addScaledVector(direction, distance_m);
    // Fixed clip planes that hold the cloud from any distance the controls allow.
    this.camera.near = radius_m * 1e-3;
    this.camera.far = radius_m * 100;
    this.camera.updateProjectionMatrix();
    this.controls.target.copy(center);
    this.controls.minDistance = radius_m * 0.01;
    this.controls.maxDistance = radius_m * 20;
    this.controls.update();  // emits 'change', which renders
    this.requestRender();
  };

  // Sets the canvas to the div's width (height from data-height-px, else half the width within
  // 320..640 px) and renders; a size already in place is left alone.
  CloudView.prototype.resize = function () {
    var width_px = Math.floor(this.div.clientWidth);
    if (width_px <= 0) return;  // a collapsed section; the observer calls again when shown
    var height_px = Number(this.div.dataset.heightPx) ||
                    Math.min(Math.max(Math.round(width_px * 0.5), 320), 640);
    if (width_px === this.width_px && height_px === this.height_px) return;
    this.width_px = width_px;
    this.height_px = height_px;
    this.renderer.setSize(width_px, height_px);
    this.camera.aspect = width_px / height_px;
    this.camera.updateProjectionMatrix();
    this.renderNow();
    window.mmcalReport.publishLayout();
  };

  // Fills the colour buffer for a mode and shows its colour bar.
  CloudView.prototype.setMode = function (key) {
    var cloud = this.cloud, colors = this.colors, n = cloud.count, i;
    var mode = MODES.filter(function (m) { return m.key === key; })[0];
    this.legend.textContent = '';
    if (!mode || !cloud[mode.field]) {
      for (i = 0; i < n * 3; ++i) colors[i] = 0.35;  // no colour field at all: plain grey
    } else if (mode.key === 'rgb') {
      for (i = 0; i < n * 3; ++i) colors[i] = cloud.rgb[i] / 255;
    } else {
      var values = cloud[mode.field];
      var range = displayRange(values, mode.to_display);
      var span = range ? range.hi - range.lo : 1;
      for (i = 0; i < n; ++i) {
        var v = values[i] * mode.to_display;
        if (range && Number.isFinite(v)) {
          colormap((v - range.lo) / span, colors, 3 * i);
        } else {
          colors[3 * i] = NO_VALUE_RGB[0] / 255;
          colors[3 * i + 1] = NO_VALUE_RGB[1] / 255;
          colors[3 * i + 2] = NO_VALUE_RGB[2] / 255;
        }
      }
      if (range) this.legend.appendChild(makeColorBar(mode, range));
      else this.legend.textContent = 'No finite ' + mode.title + ' value in this cloud.';
    }
    this.color_attribute.needsUpdate = true;
    this.requestRender();
  };

  // Renders once at the next frame however many changes came in between.
  CloudView.prototype.requestRender = function () {
    if (this.render_pending) return;
    this.render_pending = true;
    var self = this;
    requestAnimationFrame(function () { self.renderNow(); });
  };

  CloudView.prototype.renderNow = function () {
    this.render_pending = false;
    if (this.constructed && this.width_px) this.renderer.render(this.scene, this.camera);
  };

  // Creates every view of the page; a view that cannot be made shows why in its div.
  function createViews() {
    var divs = document.querySelectorAll('div.cloud-view');
    if (divs.length === 0) return;
    var reason = null;
    if (typeof THREE === 'undefined' || !THREE.OrbitControls) {
      reason = 'three.js or its OrbitControls is missing from this report';
    } else if (!webglAvailable()) {
      reason = 'WebGL is not available in this browser';
    }
    if (reason) {
      divs.forEach(function (div) {
        showMessage(div, 'The 3D view cannot be shown: ' + reason + '.');
      });
      console.error('mmcal viewer error: ' + reason + '; ' + divs.length + ' view(s) not shown');
      return;
    }
    divs.forEach(function (div) {
      var cloud;
      try {
        cloud = readCloud(div.dataset.cloud);
      } catch (e) {
        showMessage(div, 'The 3D view cannot be shown: cloud "' + div.dataset.cloud + '": ' +
                    e.message + '.');
        console.error('mmcal viewer error: cloud "' + div.dataset.cloud + '": ' + e.message);
        return;
      }
      try {
        var view = new CloudView(div, cloud);
        window.mmcalReport.registerView(view.canvas);
      } catch (e) {
        // three.js has already logged a WebGL context failure with console.error.
        showMessage(div, 'The 3D view cannot be shown: ' + e.message);
        if (!/WebGL/.test(e.message)) console.error('mmcal viewer error: ' + e.message);
      }
    });
  }

  if (window.mmcalReport) {
    window.mmcalReport.addRenderer('cloud views', createViews);
  } else {
    console.error('mmcal viewer error: report.js must be inlined before viewer.js');
  }
})();
