// Printing (Ctrl+P, or a browser's PDF). A printed page is narrower than the screen the
// figures were drawn for, and a WebGL canvas (the 3-D figures) prints blank. So, before
// printing, every figure is drawn again at the width of the printed page's content (that of
// .print-width in the style sheet) and a little lower; a 3-D figure's legend goes below its
// scene, and each scene is copied into a plain canvas, which prints. After printing, the
// figures get the screen's layout back. Every collapsed <details> prints open: the input
// files belong on the printed report.
(function () {
  "use strict";
  var PRINT_HEIGHT = 0.66; // of a figure's screen height
  var PRINT_HEIGHT_ROWS = 0.6; // of a figure with 3 rows of panels or more (the residuals: half a page is room enough)
  var PRINT_TITLE_SIZE = 12; // px: a title as long as the screen's width fits the page's
  var PRINT_FONT_SIZE = 10; // px: ticks and axis titles, as small as the tables' text (screen: 12)
  var PRINT_ANNOTATION_SIZE = 10; // px: the subplot titles (plotly's default 16)
  var PRINT_LEGEND_SIZE = 9; // px: a legend as tall as the screen's fits the lower figure
  var saved = [];

  function printWidth() {
    var probe = document.createElement("div");
    probe.className = "print-width";
    document.body.appendChild(probe);
    var width = Math.floor(probe.getBoundingClientRect().width);
    probe.remove();
    return width;
  }

  // plotly.py gives the figure's height to a <div> around the plot (the plot fills it)
  function sizedBox(gd) {
    return /px$/.test(gd.style.height) || !gd.parentNode ? gd : gd.parentNode;
  }

  function scenes(gd) {
    return Object.keys(gd._fullLayout || {}).filter(function (key) { return /^scene\d*$/.test(key); });
  }

  // The scene is drawn again now (plotly's internal scene object: it would otherwise redraw on
  // the next animation frame, after the page was printed), then its canvas is copied while
  // its drawing buffer still holds the picture.
  function copyScene(gd, key) {
    var scene = gd._fullLayout[key]._scene;
    if (!scene || !scene.glplot || !scene.canvas) return;
    scene.glplot.redraw();
    var gl = scene.canvas;
    var copy = document.createElement("canvas");
    copy.className = "print-copy";
    copy.width = gl.width;
    copy.height = gl.height;
    copy.style.cssText = gl.style.cssText;
    copy.getContext("2d").drawImage(gl, 0, 0);
    gl.parentNode.insertBefore(copy, gl.nextSibling);
  }

  // How much taller the figure must be for its legend to show whole, not scrolled (plotly's
  // internal legend sizes: the legend's height and the height it was given)
  function legendDeficit(gd) {
    var legend = gd._fullLayout && gd._fullLayout.legend;
    if (!legend || !(legend._height > legend._effHeight)) return 0;
    return Math.ceil(legend._height - legend._effHeight) + 4;
  }

  // Rows of panels: the distinct vertical domains of the figure's y axes
  function panelRows(layout) {
    var starts = {};
    Object.keys(layout).forEach(function (key) {
      if (/^yaxis\d*$/.test(key) && layout[key].domain) starts[layout[key].domain[0].toFixed(3)] = true;
    });
    return Object.keys(starts).length;
  }

  // What the printed figure changes, and the layout's values to restore afterwards: the
  // width, height, title and legend; the subplot titles (annotations) smaller
  function printUpdate(gd, width) {
    var layout = gd.layout;
    var update = {
      width: width,
      height: Math.round(
        (layout.height || gd._fullLayout.height) * (panelRows(layout) >= 3 ? PRINT_HEIGHT_ROWS : PRINT_HEIGHT)
      ),
      "font.size": PRINT_FONT_SIZE,
      "title.font.size": PRINT_TITLE_SIZE,
      "legend.font.size": PRINT_LEGEND_SIZE,
      "legend.tracegroupgap": 2,
    };
    if (scenes(gd).length) {
      Object.assign(update, {"legend.orientation": "h", "legend.x": 0, "legend.xanchor": "left", "legend.y": 0, "legend.yanchor": "top"});
    }
    (layout.annotations || []).forEach(function (a, i) {
      var size = a.font && a.font.size;
      if (!size || size > PRINT_ANNOTATION_SIZE) update["annotations[" + i + "].font.size"] = PRINT_ANNOTATION_SIZE;
    });
    var restore = {};
    Object.keys(update).forEach(function (key) {
      var value = key.split(".").reduce(function (o, k) {
        var m = /^(\w+)\[(\d+)\]$/.exec(k);
        if (o === undefined || o === null) return undefined;
        return m ? (o[m[1]] || [])[+m[2]] : o[k];
      }, layout);
      restore[key] = value === undefined ? null : value;
    });
    return {update: update, restore: restore};
  }

  window.addEventListener("beforeprint", function () {
    document.querySelectorAll("details").forEach(function (d) { d.open = true; });
    var width = printWidth();
    document.querySelectorAll(".js-plotly-plot").forEach(function (gd) {
      var change = printUpdate(gd, width);
      var box = sizedBox(gd);
      saved.push({gd: gd, restore: change.restore, box: box, boxHeight: box.style.height});
      box.style.height = change.update.height + "px";
      Plotly.relayout(gd, change.update);
      var taller = legendDeficit(gd);
      if (taller) {
        box.style.height = change.update.height + taller + "px";
        Plotly.relayout(gd, {height: change.update.height + taller});
      }
      scenes(gd).forEach(function (key) { copyScene(gd, key); });
    });
  });

  window.addEventListener("afterprint", function () {
    document.querySelectorAll("canvas.print-copy").forEach(function (copy) { copy.remove(); });
    saved.forEach(function (s) {
      s.box.style.height = s.boxHeight;
      Plotly.relayout(s.gd, s.restore);
    });
    saved = [];
  });
})();
