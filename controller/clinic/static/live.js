// The live view of a session: the clinic's status stream (server-sent events, 20 per second) drawn
// into the page, and the buttons sent without leaving the page. The stream reconnects by itself
// (the server asks for a retry after 1 s); the session runs on whether or not a page watches it.
(function () {
  "use strict";
  var root = document.getElementById("live");
  if (!root) { return; }
  var csrf = root.getAttribute("data-csrf");
  var $ = function (id) { return document.getElementById(id); };
  var seen = {};
  var lastRep = null;

  function clock(s) {
    s = Math.max(0, Math.round(s || 0));
    var m = Math.floor(s / 60), r = s % 60;
    return m + ":" + (r < 10 ? "0" : "") + r;
  }
  function text(id, value) { var el = $(id); if (el && el.textContent !== String(value)) { el.textContent = value; } }

  function joints(st, thresholds) {
    var table = $("joints");
    var names = Object.keys(st.posture_deg || {});
    while (table.rows.length > names.length + 1) { table.deleteRow(-1); }
    names.forEach(function (j, i) {
      var row = table.rows[i + 1] || table.insertRow(-1);
      while (row.cells.length < 6) { row.insertCell(-1); }
      var reached = (st.reached_deg || {})[j];
      var load = (st.load || {})[j];
      var limit = thresholds[j];
      var vals = [j, fmt(st.posture_deg[j]), fmt((st.feedback_deg || {})[j]),
                  reached ? fmt(reached[0]) + " - " + fmt(reached[1]) : "",
                  load === undefined ? "" : load.toFixed(3), limit === undefined ? "" : Number(limit).toFixed(2)];
      vals.forEach(function (v, k) { if (row.cells[k].textContent !== v) { row.cells[k].textContent = v; } });
      row.className = (load !== undefined && limit !== undefined && load > limit) ? "over" : "";
    });
  }
  function fmt(v) { return v === undefined || v === null ? "" : Number(v).toFixed(1) + "°"; }

  function events(list) {
    var ul = $("events");
    (list || []).forEach(function (e) {
      var key = e.event + ":" + e.wall + ":" + (e.rep_index === undefined ? "" : e.rep_index);
      if (seen[key] || e.event === "rep") { return; }
      seen[key] = true;
      var li = document.createElement("li");
      li.className = e.event;
      var what = e.event;
      if (e.event === "reversal") {
        what = "reversal: " + e.joint + " at " + e.angle_deg + "°, load " + e.load + " (threshold " + e.threshold +
               "), " + e.in_a_row + " in a row";
      } else if (e.event === "session_end") {
        what = "session ended: " + e.reason;
      } else if (e.event === "fault") {
        what = "fault: servo " + e.servo + ": " + (e.errors || []).join(", ");
      }
      li.textContent = clock(e.session_s) + "  " + what;
      ul.insertBefore(li, ul.firstChild);
    });
  }

  function draw(data) {
    var st = data.status || {};
    if (st.block !== undefined) {
      text("block", st.block + "/" + st.blocks + " " + st.block_name);
      text("set", st.set + "/" + st.sets);
      text("rep", st.rep + "/" + st.reps_in_set);
      if (st.rep_index !== lastRep) {
        lastRep = st.rep_index;
        $("rep-index").value = st.rep_index;
        text("note-rep", "(rep " + (st.rep_index + 1) + ")");
      }
    }
    text("left", clock(st.remaining_s));
    text("done", (st.reps_done || 0) + "/" + (st.reps_planned || 0));
    text("reversals", st.reversals || 0);
    text("step", st.step || "");
    $("progress").value = st.fraction || 0;
    var state = data.ended ? "ended: " + (data.end_reason || "") : st.stopping ? "stopping (ramp to rest)" :
                st.paused ? "PAUSED" : "running";
    text("state", state);
    $("pause").disabled = !!(data.ended || st.paused || st.stopping);
    $("resume").disabled = !!(data.ended || !st.paused || st.stopping);
    $("skip").disabled = $("stop").disabled = !!(data.ended || st.stopping);
    joints(st, data.thresholds || {});
    events(data.events);
    if (data.session_id) { root.setAttribute("data-session", data.session_id); $("to-session").href = "/sessions/" + data.session_id; }
    if (data.ended) { $("after").classList.remove("hidden"); }
    if (data.message) { text("lines", data.message); }
    root.setAttribute("data-version", data.version);
  }

  function send(url, body) {
    body.append("csrf", csrf);
    return fetch(url, {method: "POST", body: body, headers: {"X-CSRF-Token": csrf}, credentials: "same-origin"})
      .then(function (r) { return r.json(); });
  }
  $("controls").addEventListener("click", function (ev) {
    var b = ev.target.closest("button");
    if (!b) { return; }
    ev.preventDefault();
    var body = new FormData();
    body.append("action", b.value);
    send("/live/control", body).then(function (r) { if (r.error) { text("state", r.error); } });
  });
  $("rep-note").addEventListener("submit", function (ev) {
    ev.preventDefault();
    var form = ev.target;
    var body = new FormData(form);
    body.delete("csrf");
    send("/live/rep-note", body).then(function (r) {
      text("note-said", r.error ? r.error : "saved for rep " + (r.ok + 1));
      if (!r.error) { $("rep-pain").value = ""; $("rep-comment").value = ""; }
    });
  });

  var source = new EventSource("/live/stream");
  source.onmessage = function (ev) { draw(JSON.parse(ev.data)); };
  source.onerror = function () { text("state", "reconnecting..."); };
}());
