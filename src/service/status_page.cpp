#include "service/status_page.hpp"

namespace pickcell::service {
namespace {

// Values come from /status.json and are put in with textContent only; image URLs are built from
// names that match the server's own name rule, so nothing the cell reports becomes markup.
constexpr std::string_view kPage = R"html(<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>pickcell status</title>
<style>
  :root { --ok: #1b7f3b; --warn: #b26a00; --bad: #b3261e; --muted: #5f6368; }
  * { box-sizing: border-box; }
  body { margin: 0; font: 16px/1.4 system-ui, sans-serif; color: #202124; background: #f4f5f7; }
  header { display: flex; flex-wrap: wrap; align-items: center; gap: .5rem 1rem;
           padding: .75rem 1rem; background: #202124; color: #fff; }
  header h1 { font-size: 1.1rem; margin: 0; }
  #state { font-weight: 700; padding: .15rem .6rem; border-radius: 1rem; background: var(--muted); }
  #state.ready { background: var(--ok); } #state.busy { background: #1a73e8; }
  #state.fault { background: var(--bad); } #state.booting { background: var(--warn); }
  #offline { display: none; color: #ffb4ab; }
  body[data-online="0"] #offline { display: inline; }
  main { display: grid; gap: 1rem; padding: 1rem;
         grid-template-columns: repeat(auto-fit, minmax(300px, 1fr)); }
  section { background: #fff; border-radius: .5rem; padding: .75rem 1rem;
            box-shadow: 0 1px 2px rgba(0,0,0,.15); min-width: 0; }
  section.wide { grid-column: 1 / -1; }
  h2 { font-size: 1rem; margin: 0 0 .5rem; color: var(--muted); }
  dl { display: grid; grid-template-columns: max-content 1fr; gap: .2rem .75rem; margin: 0; }
  dt { color: var(--muted); } dd { margin: 0; font-variant-numeric: tabular-nums; }
  table { border-collapse: collapse; width: 100%; font-variant-numeric: tabular-nums; }
  td { padding: .15rem 0; border-bottom: 1px solid #eee; } td:last-child { text-align: right; }
  tr.failure td:first-child { color: var(--bad); }
  #fault-box { display: none; border-left: 4px solid var(--bad); }
  body[data-fault="1"] #fault-box { display: block; }
  figure { margin: 0; } figure img { display: block; width: 100%; max-width: 1280px; height: auto;
                                     background: #ddd; border-radius: .25rem; }
  figcaption { color: var(--muted); font-size: .85rem; margin-top: .3rem; overflow-wrap: anywhere; }
  #failures { display: flex; flex-wrap: wrap; gap: .5rem; }
  #failures a img { width: 140px; height: auto; border-radius: .25rem; background: #ddd; }
  .none { color: var(--muted); font-style: italic; }
  a { color: #1a73e8; }
  @media (max-width: 600px) {
    main { grid-template-columns: 1fr; padding: .5rem; gap: .5rem; }
    #failures a img { width: calc(50vw - 2rem); }
  }
</style>
</head>
<body data-updates="0" data-online="1" data-fault="0">
<header>
  <h1>pickcell</h1><span id="state">…</span><span id="version"></span>
  <span id="offline">no answer from the cell</span>
</header>
<main>
  <section id="fault-box" class="wide"><h2>Fault</h2>
    <div><strong id="fault"></strong> <span id="fault-reason"></span></div></section>
  <section><h2>Cycles</h2><dl>
    <dt>cycle p50</dt><dd id="p50">–</dd><dt>cycle p99</dt><dd id="p99">–</dd>
    <dt>requests</dt><dd id="cycles">0</dd></dl>
    <table id="counts"><tbody></tbody></table></section>
  <section><h2>Cell</h2><dl>
    <dt>Modbus clients</dt><dd id="modbus-clients">–</dd>
    <dt>heartbeat</dt><dd id="heartbeat">–</dd>
    <dt>records dropped</dt><dd id="records-dropped">–</dd></dl></section>
  <section><h2>Calibration</h2><dl>
    <dt>active</dt><dd id="cal-active">–</dd><dt>created</dt><dd id="cal-created">–</dd>
    <dt>verdict</dt><dd id="cal-verdict">–</dd><dt>sigma</dt><dd id="cal-sigma">–</dd>
    <dt>file</dt><dd id="cal-file">–</dd></dl>
    <p><a href="/calibration/report/">calibration report</a></p></section>
  <section class="wide"><h2>Last image</h2>
    <figure><img id="last-image" alt="last image with its overlay" hidden>
      <figcaption id="last-caption" class="none">no image recorded yet</figcaption></figure>
  </section>
  <section class="wide"><h2>Last failures</h2>
    <div id="failures"><span class="none">none</span></div>
    <p><a href="/records/">all records</a> · <a href="/metrics">metrics</a> ·
       <a href="/status.json">status.json</a></p></section>
</main>
<script>
"use strict";
const $ = (id) => document.getElementById(id);
const NAME = /^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$/;
const recordUrl = (name) =>
  (typeof name === "string" && NAME.test(name)) ? "/records/" + name + ".png" : null;
const text = (id, value) => {
  $(id).textContent = value === null || value === undefined ? "–" : String(value);
};
const ms = (v) => v === null || v === undefined ? "–" : v.toFixed(1) + " ms";
let lastHeartbeat = null, stalled = 0;

function renderCounts(counts) {
  const body = $("counts").tBodies[0];
  body.replaceChildren();
  for (const [name, count] of Object.entries(counts).sort((a, b) => b[1] - a[1])) {
    const row = body.insertRow();
    row.dataset.result = name; row.dataset.count = String(count);
    if (name !== "success") row.className = "failure";
    row.insertCell().textContent = name;
    row.insertCell().textContent = String(count);
  }
}

function renderImage(s) {
  const img = $("last-image"), caption = $("last-caption");
  const url = recordUrl(s.last_overlay) || recordUrl(s.last_image);
  if (!url) {
    img.hidden = true;
    caption.className = "none";
    caption.textContent = "no image recorded yet";
    return;
  }
  if (img.dataset.src !== url) {
    img.dataset.src = url;
    delete img.dataset.naturalWidth; delete img.dataset.naturalHeight;
    img.onload = () => { img.dataset.naturalWidth = String(img.naturalWidth);
                         img.dataset.naturalHeight = String(img.naturalHeight); };
    img.src = url;
    caption.className = ""; caption.replaceChildren();
    for (const [label, name] of [["overlay", s.last_overlay], ["image", s.last_image]]) {
      const link = recordUrl(name);
      if (!link) continue;
      const a = document.createElement("a"); a.href = link; a.textContent = label + " " + name;
      if (caption.childNodes.length) caption.append(" · ");
      caption.append(a);
    }
  }
  img.hidden = false;
}

function renderFailures(names) {
  const box = $("failures");
  const urls = (names || []).map(recordUrl).filter((u) => u);
  if (box.dataset.list === urls.join(" ")) return;
  box.dataset.list = urls.join(" ");
  box.replaceChildren();
  if (!urls.length) {
    const none = document.createElement("span");
    none.className = "none";
    none.textContent = "none";
    box.append(none);
    return;
  }
  for (const url of urls) {
    const a = document.createElement("a"); a.href = url;
    const img = document.createElement("img"); img.src = url; img.alt = url; img.loading = "lazy";
    a.append(img); box.append(a);
  }
}

function render(s) {
  const state = $("state");
  state.textContent = s.state; state.className = s.state;
  text("version", s.version ? "v" + s.version : "");
  document.body.dataset.fault = s.fault ? "1" : "0";
  text("fault", s.fault); $("fault-reason").textContent = s.fault_reason || "";
  text("p50", ms(s.cycle_ms.p50)); text("p99", ms(s.cycle_ms.p99)); text("cycles", s.cycles);
  renderCounts(s.counts);
  text("modbus-clients", s.modbus_clients);
  stalled = (lastHeartbeat === s.heartbeat) ? stalled + 1 : 0;
  lastHeartbeat = s.heartbeat;
  text("heartbeat", s.heartbeat + (stalled >= 3 ? " (not changing)" : ""));
  text("records-dropped", s.records_dropped);
  const c = s.calibration;
  text("cal-active", c.active ? "yes" : "none");
  text("cal-created", c.created); text("cal-verdict", c.verdict); text("cal-file", c.file);
  text("cal-sigma", c.sigma_mm === null ? null : c.sigma_mm.toFixed(3) + " mm, " +
       (c.sigma_deg === null ? "–" : c.sigma_deg.toFixed(4) + " deg"));
  renderImage(s);
  renderFailures(s.last_failures);
  document.body.dataset.updates = String(Number(document.body.dataset.updates) + 1);
}

async function refresh() {
  try {
    const response = await fetch("/status.json", { cache: "no-store" });
    if (!response.ok) throw new Error(response.status);
    render(await response.json());
    document.body.dataset.online = "1";
  } catch (e) {
    document.body.dataset.online = "0";
  }
  setTimeout(refresh, 1000);
}
refresh();
</script>
</body>
</html>
)html";

}  // namespace

std::string_view statusPageHtml() {
  return kPage;
}

const char* statusPageContentSecurityPolicy() {
  return "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
         "img-src 'self'; connect-src 'self'; base-uri 'none'; form-action 'none'; "
         "frame-ancestors 'none'";
}

}  // namespace pickcell::service
