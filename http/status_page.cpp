#include "http/status_page.h"

namespace lumenfarm {

namespace {

constexpr std::string_view kPage = R"html(<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>lumenfarm</title>
<style>
body { font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; color: #222; }
h1 { font-size: 1.4em; margin: 0 0 .2em; } h2 { font-size: 1.1em; margin: 1.2em 0 .4em; }
table { border-collapse: collapse; } td, th { padding: .2em .8em; text-align: left; }
th { border-bottom: 1px solid #999; } tr:nth-child(even) td { background: #f3f3f3; }
.jobs { display: flex; flex-wrap: wrap; gap: 1em; }
.job { border: 1px solid #ccc; padding: .6em; border-radius: 4px; }
.job img { display: block; image-rendering: pixelated; min-width: 256px; margin-top: .4em;
           background: #000; }
#error { color: #b00; }
</style>
</head>
<body>
<h1>lumenfarm coordinator</h1>
<div id="summary">loading&hellip;</div>
<div id="error"></div>
<h2>Jobs</h2>
<div id="jobs" class="jobs"></div>
<h2>Workers</h2>
<table id="workers"><thead><tr><th>worker</th><th>host</th><th>cores</th><th>threads</th>
<th>state</th><th>leases</th><th>iterations</th><th>it/s</th><th>last heard</th></tr></thead>
<tbody></tbody></table>
<script>
"use strict";
const images = {};  // job id -> the <img> of its preview, kept across redraws
function text(tag, s, cls) {
  const e = document.createElement(tag);
  e.textContent = s;
  if (cls) e.className = cls;
  return e;
}
function fixed(x, d) { return (typeof x === "number") ? x.toFixed(d) : "-"; }
function jobBox(job, state, previews) {
  const box = document.createElement("div");
  box.className = "job";
  box.id = "job-" + job.id;
  const priority = job.priority !== undefined ? ", priority " + job.priority : "";
  box.appendChild(text("b", "job " + job.id + " (" + state + priority + ")"));
  box.appendChild(text("div", job.scene || ""));
  const done = job.done !== undefined ? job.done : job.iterations_done;
  const count = job.asked !== undefined ? job.asked : job.iterations_requested;
  const budget = job.budget_s !== undefined ? job.budget_s : job.time_budget_s;
  const rate = job.it_per_s !== undefined ? job.it_per_s : job.iterations_per_s;
  box.appendChild(text("div", "iterations " + done + " of " + (count ? count : budget + " s") +
                       (job.leases !== undefined ? ", leases " + job.leases : "") +
                       (rate !== undefined ? ", " + fixed(rate, 1) + " it/s" : "") +
                       (typeof job.eta_s === "number" ? ", ETA " + fixed(job.eta_s, 0) + " s"
                                                      : "")));
  if (job.error) box.appendChild(text("div", job.error));
  const p = previews[String(job.id)];
  if (p) {
    let img = images[job.id];
    if (!img) { img = images[job.id] = document.createElement("img"); img.alt = "preview"; }
    const src = p.url + "?v=" + p.version;
    if (img.getAttribute("src") !== src) img.src = src;
    box.appendChild(img);
  }
  return box;
}
function draw(s) {
  const jobs = document.getElementById("jobs");
  jobs.replaceChildren();
  if (s.jobs) {  // the job list of `lumenfarm jobs`: running, queued, finished
    for (const j of s.jobs) {
      if (s.job && s.job.id === j.id) j.leases = s.job.leases;
      const stopping = s.job && s.job.id === j.id && s.job.stopping;
      jobs.appendChild(jobBox(j, stopping ? "stopping" : j.state, s.previews));
    }
  } else {
    if (s.job) {
      s.job.iterations_per_s = s.iterations_per_s;
      jobs.appendChild(jobBox(s.job, s.job.stopping ? "stopping" : "running", s.previews));
    }
    for (const q of s.queued || []) jobs.appendChild(jobBox(q, "queued", s.previews));
    for (const f of s.finished || []) jobs.appendChild(jobBox(f, f.state, s.previews));
  }
  if (!jobs.firstChild) jobs.appendChild(text("div", "no jobs yet"));
  const body = document.querySelector("#workers tbody");
  body.replaceChildren();
  for (const w of s.workers || []) {
    const tr = document.createElement("tr");
    tr.className = "worker";
    for (const v of [w.name, w.host, (w.cores || []).join(","), w.threads, w.state,
                     w.leases, w.iterations_done === undefined ? "-" : w.iterations_done,
                     fixed(w.iterations_per_s, 1), fixed(Math.max(0, w.last_heard_s), 1) + " s"])
      tr.appendChild(text("td", String(v)));
    body.appendChild(tr);
  }
  document.getElementById("summary").textContent =
      (s.workers || []).length + " worker(s), " + fixed(s.iterations_per_s, 1) +
      " it/s, " + (s.queued || []).length + " queued, " + s.messages_dropped +
      " message(s) dropped";
}
async function poll() {
  try {
    const r = await fetch("/api/status", {cache: "no-store"});
    draw(await r.json());
    document.getElementById("error").textContent = "";
  } catch (e) {
    document.getElementById("error").textContent = "no answer from the coordinator";
  }
  setTimeout(poll, 1000);
}
poll();
</script>
</body>
</html>
)html";

}  // namespace

std::string_view StatusPageHtml() { return kPage; }

}  // namespace lumenfarm
