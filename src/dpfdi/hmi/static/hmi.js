// dpfdi operator station: refresh the live part of the page and the alarm summary when the
// store changes (the server pushes a "change" event).
(function () {
  "use strict";
  if (!window.EventSource) { return; }
  var live = document.getElementById("live");
  var state = document.getElementById("link-state");
  var summary = document.getElementById("alarm-summary");
  var busy = false, again = false;
  // The alarms the operator selected, kept across refreshes of the list.
  var selected = {};
  document.addEventListener("change", function (event) {
    var box = event.target;
    if (box.classList && box.classList.contains("select")) {
      if (box.checked) { selected[box.value] = true; } else { delete selected[box.value]; }
    }
  });

  function refreshSummary() {
    if (!summary) { return Promise.resolve(); }
    return fetch("/api/alarms/summary", { credentials: "same-origin" })
      .then(function (response) { return response.ok ? response.json() : null; })
      .then(function (counts) {
        if (counts) {
          summary.textContent = counts.standing + " standing, " + counts.unacknowledged +
            " unacknowledged";
          summary.className = "summary" + (counts.unacknowledged ? " abnormal" : "");
        }
      });
  }

  function refreshLive() {
    if (!live) { return Promise.resolve(); }
    return fetch(window.location.href, { headers: { "X-Fragment": "1" },
                                         credentials: "same-origin" })
      .then(function (response) { return response.ok ? response.text() : null; })
      .then(function (html) {
        if (html !== null) {
          live.innerHTML = html;
          Object.keys(selected).forEach(function (value) {
            var box = document.querySelector('input.select[value="' + value + '"]');
            if (box) { box.checked = true; }
          });
          document.body.dataset.refreshed = String(Date.now());
        }
      });
  }

  function refresh() {
    if (busy) { again = true; return; }
    busy = true;
    Promise.all([refreshLive(), refreshSummary()])
      .catch(function () {})
      .then(function () {
        busy = false;
        if (again) { again = false; refresh(); }
      });
  }

  var source = new EventSource("/live");
  source.addEventListener("change", refresh);
  source.onopen = function () { if (state) { state.className = "link"; } };
  source.onerror = function () { if (state) { state.className = "link down"; } };
})();
