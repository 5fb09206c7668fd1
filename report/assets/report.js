// mmcal report page behaviour: error capture, table of contents, collapsible sections, and the
// data-* attributes on <body> that scripts/report_browser_check.py reads after rendering.
//
// Inlined FIRST, in <head>, before any other script, so that an error in a later script
// (three.js, viewer.js) is caught and counted. Plain ES2017, no modules, no fetches.
//
// Attributes set on <body> once the page has rendered (the window's load event):
//   data-errors          number of errors caught (console.error, uncaught exceptions,
//                        unhandled rejections, elements that failed to load)
//   data-plots           number of <svg class="plot"> elements
//   data-views           number of 3D views created (viewer.js registers them)
//   data-plot-rects      JSON [[x, y, w, h], ...] page rectangles (CSS px) of each svg.plot
//   data-view-rects      JSON [[x, y, w, h], ...] page rectangles (CSS px) of each 3D canvas
//   data-page-height     the document's full height (CSS px), for a full-page screenshot
//   data-dom-ready-ms    performance.now() when DOMContentLoaded was handled
//   data-render-ms       performance.now() when the renderers (3D views) had finished
//   data-load-ms         performance.now() at the load event, when data-ready is set
//   data-first-paint-ms  first-contentful-paint start time (set when the browser reports it;
//                        headless Chromium does not)
//   data-first-frame-ms  performance.now() in the first animation frame after the load event
//                        (set just after data-ready)
//   data-ready="1"       all of the above is final
// The caught messages are kept in a hidden <pre id="mmcal-errors">, one a line.
(function () {
  'use strict';

  // ---- Error capture -------------------------------------------------------------------------
  var error_messages = [];
  var original_console_error = console.error;

  // Writes the error count and messages into the page; before <body> exists this waits for
  // DOMContentLoaded, which calls it again.
  function publishErrors() {
    var body = document.body;
    if (!body) return;
    body.dataset.errors = String(error_messages.length);
    var pre = document.getElementById('mmcal-errors');
    if (!pre) {
      pre = document.createElement('pre');
      pre.id = 'mmcal-errors';
      pre.hidden = true;
      body.appendChild(pre);
    }
    pre.textContent = error_messages.join('\n');
  }

  function recordError(message) {
    error_messages.push(String(message));
    publishErrors();
  }

  // Turns console.error's arguments into one line (Error objects by their stack's first line).
  function formatArgs(args) {
    return Array.prototype.map.call(args, function (arg) {
      if (arg instanceof Error) return arg.name + ': ' + arg.message;
      if (typeof arg === 'object') {
        try { return JSON.stringify(arg); } catch (e) { return String(arg); }
      }
      return String(arg);
    }).join(' ');
  }

  console.error = function () {
    recordError('console.error: ' + formatArgs(arguments));
    return original_console_error.apply(console, arguments);
  };

  window.onerror = function (message, source, line, column, error) {
    var where = source ? ' (' + source.split('/').pop() + ':' + line + ':' + column + ')' : '';
    recordError('uncaught: ' + (error && error.stack ? error.stack.split('\n')[0] : message) +
                where);
    return false;  // let the browser log it too (the checker's second source)
  };

  window.addEventListener('unhandledrejection', function (event) {
    var reason = event.reason;
    recordError('unhandled rejection: ' +
                (reason instanceof Error ? reason.name + ': ' + reason.message : String(reason)));
  });

  // Elements that fail to load (an <img> with a broken data: URI) fire a non-bubbling error
  // event that window.onerror does not see; the capture phase does.
  window.addEventListener('error', function (event) {
    var target = event.target;
    if (target && target !== window && target.tagName) {
      recordError('failed to load <' + target.tagName.toLowerCase() + '>' +
                  (target.id ? ' #' + target.id : ''));
    }
  }, true);

  // ---- Renderers and views ---------------------------------------------------------------------
  // viewer.js (and any later renderer) registers a function that renders its part of the page;
  // they run on DOMContentLoaded, after the table of contents and the collapsible sections.
  var renderers = [];
  var view_canvases = [];
  var started = false;

  function runRenderer(name, render) {
    try {
      render();
    } catch (e) {
      recordError('renderer ' + name + ' failed: ' + (e && e.stack ? e.stack.split('\n')[0] : e));
    }
  }

  window.mmcalReport = {
    // Adds a renderer; one added after the page started (a late script) runs at once.
    addRenderer: function (name, render) {
      if (started) {
        runRenderer(name, render);
        publishLayout();
      } else {
        renderers.push({name: name, render: render});
      }
    },
    // Counts a 3D view; its canvas's rectangle goes into data-view-rects.
    registerView: function (canvas) {
      view_canvases.push(canvas);
    },
    // Re-measures the rectangles (a section was expanded, a view resized).
    publishLayout: function () { publishLayout(); },
  };

  // ---- Table of contents -----------------------------------------------------------------------
  // Gives each <section> that has an <h2> child an id (from its title, unique) and lists them in
  // <nav id="toc"> if the page has one, otherwise in a new nav before the first such section.
  function slug(text) {
    var s = text.toLowerCase().replace(/[^a-z0-9]+/g, '-').replace(/^-+|-+$/g, '');
    return s || 'section';
  }

  function sectionTitle(section) {
    for (var i = 0; i < section.children.length; ++i) {
      if (section.children[i].tagName === 'H2') return section.children[i];
    }
    return null;
  }

  function buildToc() {
    var sections = Array.prototype.filter.call(document.querySelectorAll('section'), sectionTitle);
    if (sections.length === 0) return;
    var used = {};
    var list = document.createElement('ol');
    sections.forEach(function (section) {
      var h2 = sectionTitle(section);
      var title = h2.textContent.trim();
      if (!section.id) {
        var id = slug(title), n = 2;
        while (used[id] || document.getElementById(id)) id = slug(title) + '-' + n++;
        section.id = id;
      }
      used[section.id] = true;
      var item = document.createElement('li');
      var link = document.createElement('a');
      link.href = '#' + section.id;
      link.textContent = title;
      // Jumping to a collapsed section opens it.
      link.addEventListener('click', function () { setCollapsed(section, false); });
      item.appendChild(link);
      list.appendChild(item);
    });
    var nav = document.getElementById('toc');
    if (!nav) {
      nav = document.createElement('nav');
      nav.id = 'toc';
      sections[0].parentNode.insertBefore(nav, sections[0]);
    }
    nav.classList.add('toc');
    var heading = document.createElement('h2');
    heading.textContent = 'Contents';
    nav.appendChild(heading);
    nav.appendChild(list);
  }

  // ---- Collapsible sections --------------------------------------------------------------------
  // A button in each section's <h2> hides everything in the section but the <h2>
  // (class "collapsed"; report.css hides, and shows again in print). A section written with
  // class="collapsed" starts collapsed; its plots then have no size and the checker flags them.
  function setCollapsed(section, collapsed) {
    section.classList.toggle('collapsed', collapsed);
    var button = section.querySelector(':scope > h2 > button.section-toggle');
    if (button) {
      button.setAttribute('aria-expanded', String(!collapsed));
      button.textContent = collapsed ? '\u25b8' : '\u25be';  // right / down triangle
      button.title = collapsed ? 'Show section' : 'Hide section';
    }
    publishLayout();
  }

  function makeCollapsible() {
    document.querySelectorAll('section').forEach(function (section) {
      var h2 = sectionTitle(section);
      if (!h2) return;
      var button = document.createElement('button');
      button.type = 'button';
      button.className = 'section-toggle';
      button.addEventListener('click', function () {
        setCollapsed(section, !section.classList.contains('collapsed'));
      });
      h2.insertBefore(button, h2.firstChild);
      setCollapsed(section, section.classList.contains('collapsed'));
    });
  }

  // ---- Layout attributes for the checker -------------------------------------------------------
  // [x, y, w, h] of an element in page coordinates (CSS px), rounded to 0.1 px.
  function pageRect(element) {
    var r = element.getBoundingClientRect();
    var round = function (v) { return Math.round(v * 10) / 10; };
    return [round(r.left + window.scrollX), round(r.top + window.scrollY),
            round(r.width), round(r.height)];
  }

  function publishLayout() {
    var body = document.body;
    if (!body || !started) return;
    var plots = document.querySelectorAll('svg.plot');
    body.dataset.plots = String(plots.length);
    body.dataset.views = String(view_canvases.length);
    body.dataset.plotRects = JSON.stringify(Array.prototype.map.call(plots, pageRect));
    body.dataset.viewRects = JSON.stringify(view_canvases.map(pageRect));
    body.dataset.pageHeight = String(Math.ceil(Math.max(
        document.documentElement.scrollHeight, body.scrollHeight)));
  }

  // first-contentful-paint arrives after our code has run; a buffered observer also sees it
  // when it happened before the observer was made.
  function watchFirstPaint() {
    if (typeof PerformanceObserver === 'undefined') return;
    try {
      new PerformanceObserver(function (list) {
        list.getEntries().forEach(function (entry) {
          if (entry.name === 'first-contentful-paint' && document.body) {
            document.body.dataset.firstPaintMs = entry.startTime.toFixed(1);
          }
        });
      }).observe({type: 'paint', buffered: true});
    } catch (e) {
      // A browser without paint timing: data-first-paint-ms stays absent.
    }
  }

  function finish() {
    publishLayout();
    document.body.dataset.loadMs = performance.now().toFixed(1);
    document.body.dataset.ready = '1';
    // Headless Chromium reports no paint timing: the first animation frame after the load
    // event (when the rendered page is first composited) stands in for it.
    requestAnimationFrame(function () {
      document.body.dataset.firstFrameMs = performance.now().toFixed(1);
    });
  }

  document.addEventListener('DOMContentLoaded', function () {
    started = true;
    document.body.dataset.domReadyMs = performance.now().toFixed(1);
    publishErrors();
    watchFirstPaint();
    runRenderer('table of contents', buildToc);
    runRenderer('collapsible sections', makeCollapsible);
    renderers.forEach(function (r) { runRenderer(r.name, r.render); });
    document.body.dataset.renderMs = performance.now().toFixed(1);
    // Images (data: URIs) may still change the layout until the load event.
    if (document.readyState === 'complete') {
      finish();
    } else {
      window.addEventListener('load', finish);
    }
  });
  window.addEventListener('resize', publishLayout);
})();
