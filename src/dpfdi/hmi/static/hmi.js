// dpfdi operator station: refresh the live part of the page when the store changes.
(function () {
  "use strict";
  var live = document.getElementById("live");
  var state = document.getElementById("link-state");
  if (!live || !window.EventSource) { return; }
  var busy = false, again = false;
  // The alarms the operator selected, kept across refreshes of the list.
  var selected = {};
  document.addEventListener("change", function (event) {
    var box = event.target;
    if (box.classList && box.classList.contains("select")) {
      if (box.checked) { selected[box.value] = true; } else { delete selected[box.value]; }
    }
  });

  function refresh() {
    if (busy) { again = true; return; }
    busy = true;
    fetch(window.location.href, { headers: { "X-Fragment": "1" }, credentials: "same-origin" })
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
      })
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
