// The ink recorder of the book's page "Teach it your hand".
//
// The reader writes samples of the letters or characters it asks for in a
// writing box driven by pointer events (mouse, touch and pen, with the pen's
// pressure where the device reports it). Each sample is a list of traces
// (pen-down strokes); each trace a list of points [x, y, t, f]: x to the
// right and y upwards in CSS pixels of the box, t in seconds since the page
// was opened, f the pointer's pressure in [0, 1]. The samples download as
// W3C InkML (lfdtext.writing.ink.read_inkml reads them) or as the JSON form
// of lfdtext.writing.ink.read_ink_json. Nothing leaves the page.
(function () {
  "use strict";

  var INKML_NS = "http://www.w3.org/2003/InkML";

  function Recorder(root) {
    this.root = root;
    this.box = root.querySelector("canvas.ink-box");
    this.ctx = this.box.getContext("2d");
    this.samples = [];          // accepted: {label, traces}
    this.traces = [];           // the sample being written
    this.active = null;         // the trace being drawn, with its pointerId
    this.t0 = performance.now();
    this.queue = [];
    this.bind();
    this.restart();
  }

  Recorder.prototype.field = function (name) {
    return this.root.querySelector("[data-ink=" + name + "]");
  };

  Recorder.prototype.restart = function () {
    var text = (this.field("letters").value || "").replace(/\s+/g, "");
    var repeats = Math.max(1, Math.min(50, parseInt(this.field("repeats").value, 10) || 1));
    this.queue = [];
    for (var r = 0; r < repeats; r++) {
      for (var i = 0; i < text.length; i++) this.queue.push(text[i]);
    }
    this.samples = [];
    this.traces = [];
    this.field("thumbs").innerHTML = "";
    this.update();
  };

  Recorder.prototype.current = function () {
    return this.samples.length < this.queue.length ? this.queue[this.samples.length] : null;
  };

  Recorder.prototype.update = function () {
    var label = this.current();
    var done = this.samples.length, total = this.queue.length;
    this.field("prompt").textContent = label === null
      ? "All " + total + " samples written: download them below."
      : "Write \u201c" + label + "\u201d (sample " + (done + 1) + " of " + total + ")";
    this.field("accept").disabled = label === null || this.traces.length === 0;
    this.field("undo").disabled = this.traces.length === 0;
    this.field("download").disabled = done === 0;
    this.field("download-json").disabled = done === 0;
    this.field("count").textContent = done + " sample" + (done === 1 ? "" : "s") + " recorded";
    this.draw();
  };

  Recorder.prototype.point = function (e) {
    var r = this.box.getBoundingClientRect();
    var f = e.pressure;
    if (e.pointerType === "mouse" || !(f >= 0 && f <= 1)) f = e.buttons ? 0.5 : 0;
    return [e.clientX - r.left, r.height - (e.clientY - r.top),
            (e.timeStamp || performance.now()) / 1000 - this.t0 / 1000, f];
  };

  Recorder.prototype.bind = function () {
    var self = this, box = this.box;
    box.addEventListener("pointerdown", function (e) {
      if (self.current() === null || self.active) return;
      e.preventDefault();
      if (box.setPointerCapture) box.setPointerCapture(e.pointerId);
      self.active = {id: e.pointerId, points: [self.point(e)]};
      self.draw();
    });
    box.addEventListener("pointermove", function (e) {
      if (!self.active || e.pointerId !== self.active.id) return;
      e.preventDefault();
      var events = e.getCoalescedEvents ? e.getCoalescedEvents() : [];
      if (!events.length) events = [e];
      for (var i = 0; i < events.length; i++) self.active.points.push(self.point(events[i]));
      self.draw();
    });
    function end(e) {
      if (!self.active || e.pointerId !== self.active.id) return;
      var last = self.point(e), pts = self.active.points, prev = pts[pts.length - 1];
      if (last[0] !== prev[0] || last[1] !== prev[1]) pts.push(last);
      self.traces.push(pts);
      self.active = null;
      self.update();
    }
    box.addEventListener("pointerup", end);
    box.addEventListener("pointercancel", end);
    this.field("accept").addEventListener("click", function () { self.accept(); });
    this.field("undo").addEventListener("click", function () {
      self.traces.pop();
      self.update();
    });
    this.field("restart").addEventListener("click", function () { self.restart(); });
    this.field("download").addEventListener("click", function () {
      self.save(self.inkml(), "application/inkml+xml", "inkml");
    });
    this.field("download-json").addEventListener("click", function () {
      self.save(self.json(), "application/json", "json");
    });
  };

  Recorder.prototype.accept = function () {
    var label = this.current();
    if (label === null || this.traces.length === 0) return;
    var sample = {label: label, traces: this.traces};
    this.samples.push(sample);
    this.traces = [];
    this.thumbnail(sample);
    this.update();
  };

  Recorder.prototype.strokes = function (ctx, traces, h, scale) {
    for (var i = 0; i < traces.length; i++) {
      var pts = traces[i];
      ctx.beginPath();
      for (var k = 0; k < pts.length; k++) {
        var x = pts[k][0] * scale, y = (h - pts[k][1]) * scale;
        if (k === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
      }
      if (pts.length === 1) ctx.lineTo(pts[0][0] * scale + 0.5, (h - pts[0][1]) * scale);
      ctx.stroke();
    }
  };

  Recorder.prototype.draw = function () {
    var box = this.box, ctx = this.ctx, ratio = window.devicePixelRatio || 1;
    var w = box.clientWidth, h = box.clientHeight;
    if (box.width !== Math.round(w * ratio)) {
      box.width = Math.round(w * ratio);
      box.height = Math.round(h * ratio);
    }
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    ctx.clearRect(0, 0, w, h);
    ctx.strokeStyle = "#c8d3e0";
    ctx.lineWidth = 1;
    ctx.strokeRect(0.1 * w, 0.1 * h, 0.8 * w, 0.8 * h);
    ctx.strokeStyle = "#1b2a3a";
    ctx.lineWidth = 3;
    ctx.lineCap = "round";
    ctx.lineJoin = "round";
    var all = this.active ? this.traces.concat([this.active.points]) : this.traces;
    this.strokes(ctx, all, h, 1);
  };

  Recorder.prototype.thumbnail = function (sample) {
    var c = document.createElement("canvas"), h = this.box.clientHeight;
    var scale = 64 / Math.max(this.box.clientWidth, h);
    c.width = 64;
    c.height = 64;
    c.className = "ink-thumb";
    c.title = sample.label;
    c.setAttribute("role", "img");
    c.setAttribute("aria-label", "recorded sample of " + sample.label);
    var ctx = c.getContext("2d");
    ctx.lineWidth = 1.5;
    ctx.strokeStyle = "#1b2a3a";
    this.strokes(ctx, sample.traces, h, scale);
    this.field("thumbs").appendChild(c);
  };

  function number(v, digits) {
    return String(Number(v.toFixed(digits)));
  }

  function escapeXml(s) {
    return s.replace(/&/g, "&amp;").replace(/</g, "&lt;").replace(/>/g, "&gt;");
  }

  Recorder.prototype.inkml = function () {
    var out = ['<?xml version="1.0" encoding="UTF-8"?>', '<ink xmlns="' + INKML_NS + '">',
      "  <traceFormat>", '    <channel name="X" type="decimal" units="px"/>',
      '    <channel name="Y" type="decimal" units="px"/>',
      '    <channel name="T" type="decimal" units="s"/>',
      '    <channel name="F" type="decimal"/>', "  </traceFormat>"];
    var id = 0;
    for (var s = 0; s < this.samples.length; s++) {
      var sample = this.samples[s];
      out.push("  <traceGroup>");
      out.push('    <annotation type="truth">' + escapeXml(sample.label) + "</annotation>");
      for (var i = 0; i < sample.traces.length; i++) {
        var pts = sample.traces[i].map(function (p) {
          return [number(p[0], 2), number(p[1], 2), number(p[2], 4), number(p[3], 3)].join(" ");
        });
        out.push('    <trace id="t' + (id++) + '">' + pts.join(", ") + "</trace>");
      }
      out.push("  </traceGroup>");
    }
    out.push("</ink>", "");
    return out.join("\n");
  };

  Recorder.prototype.json = function () {
    return JSON.stringify({format: "lfdtext-ink", version: 1, channels: ["X", "Y", "T", "F"],
      samples: this.samples.map(function (s) {
        return {label: s.label, traces: s.traces.map(function (tr) {
          return tr.map(function (p) {
            return [Number(p[0].toFixed(2)), Number(p[1].toFixed(2)),
                    Number(p[2].toFixed(4)), Number(p[3].toFixed(3))];
          });
        })};
      })});
  };

  Recorder.prototype.save = function (text, type, suffix) {
    var url = URL.createObjectURL(new Blob([text], {type: type}));
    var a = document.createElement("a");
    a.href = url;
    a.download = (this.field("name").value || "my-hand").replace(/[^\w.-]+/g, "_") + "." + suffix;
    document.body.appendChild(a);
    a.click();
    document.body.removeChild(a);
    setTimeout(function () { URL.revokeObjectURL(url); }, 1000);
  };

  function start() {
    var roots = document.querySelectorAll(".ink-recorder");
    for (var i = 0; i < roots.length; i++) roots[i].inkRecorder = new Recorder(roots[i]);
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
  else start();
})();
