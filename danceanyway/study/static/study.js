// The participant's page: consent, demographics, guidelines, then every dance with two Likert
// questions. All state lives on the server; the participant id in localStorage lets a reload
// or a reopened tab continue where it stopped.
"use strict";
const KEY = "danceanyway-study-participant";
const QUALITY = ["Very Unnatural: broken dance motions, broken arms or legs, torso at impossible angles",
  "Not Realistic: unnatural movements, freezing, self-collisions, mismatched proportions",
  "Looks OK: no serious problems, but the motion does not look very appealing",
  "Looks good: no problems and the dance motions look natural",
  "Looks great! The dance motions look like they could be from a real person"];
const SYNC = ["Poor: no or arbitrary movements", "Below Average: most movements appear out of sync with the audio",
  "Average: some movements are in sync, some out of sync", "Above Average: most movements appear in sync with the audio",
  "Excellent! Movements appear well synced with the audio"];
const main = document.getElementById("main");
let state = null;
const flag = (name) => `${KEY}-${state.participant}-${name}`;  // per participant

async function api(path, body) {
  const r = await fetch(path, body === undefined ? {} : { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });
  const data = await r.json();
  if (!r.ok) throw new Error(data.error || r.statusText);
  return data;
}

function sequence() {
  const out = [];
  state.pages.forEach((page, p) => page.items.forEach((item, i) => out.push({ page: p, index: i, item, last: i === page.items.length - 1 })));
  return out;
}

function progress() {
  const all = sequence().length, done = state.answered.length;
  document.getElementById("bar").style.width = `${(100 * done) / all}%`;
  document.getElementById("count").textContent = `${done} / ${all}`;
}

function welcome() {
  main.innerHTML = `<h2>Welcome</h2>
  <p>You will watch short 3D dances, each with its music, and rate every dance on two 5-point scales:
  how natural the <b>motion</b> looks and how well it is <b>synchronized</b> with the music. It takes about 15 minutes.</p>
  <p>Your answers are stored without your name. You may stop at any time; closing this page keeps your place.</p>
  <label><input type="checkbox" id="consent"> I agree to take part and for my anonymous answers to be used for research.</label>
  <p><button id="start" disabled>Start</button></p>`;
  const box = document.getElementById("consent"), start = document.getElementById("start");
  box.onchange = () => { start.disabled = !box.checked; };
  start.onclick = async () => { state = await api("/api/join", { consent: true }); localStorage.setItem(KEY, state.participant); next(); };
}

function demographics() {
  const opts = (xs) => `<option value="">(no answer)</option>` + xs.map((x) => `<option>${x}</option>`).join("");
  main.innerHTML = `<h2>About you (optional)</h2>
  <p><label>Gender <select id="gender">${opts(state.genders)}</select></label></p>
  <p><label>Age <select id="age">${opts(state.ages)}</select></label></p>
  <p><button id="go">Continue</button></p>`;
  document.getElementById("go").onclick = async () => {
    const gender = document.getElementById("gender").value, age = document.getElementById("age").value;
    if (gender || age) await api("/api/demographics", { participant: state.participant, gender, age });
    localStorage.setItem(flag("demographics"), "1");
    next();
  };
}

function guidelines() {
  const rows = QUALITY.map((q, i) => `<tr><td>${i + 1}</td><td>${q}</td><td>${SYNC[i]}</td></tr>`).join("");
  main.innerHTML = `<h2>How to rate</h2><p>Please use these guidelines for both questions.</p>
  <table class="guide"><tr><th>Score</th><th>Motion quality</th><th>Synchronization</th></tr>${rows}</table>
  <p class="note">Play each dance (with sound) before rating it. You can replay and scrub it.</p>
  <p><button id="go">I have read the guidelines</button></p>`;
  document.getElementById("go").onclick = () => { localStorage.setItem(flag("guidelines"), "1"); next(); };
}

function likert(name, labels) {
  return labels.map((text, i) => `<label title="${text}"><input type="radio" name="${name}" value="${i + 1}"> ${i + 1}</label>`).join("");
}

function dance(step) {
  const page = state.pages[step.page];
  const attention = step.last && state.attention.page === step.page && !state.attention.done;
  main.innerHTML = `<h2>Song ${step.page + 1} of ${state.pages.length} · dance ${step.index + 1} of ${page.items.length}</h2>
  <iframe id="viewer" src="/media/${step.item}.html" allow="autoplay"></iframe>
  <p class="note">Watched: <span id="watched">0.0</span> s</p>
  <fieldset><legend>Motion quality (1 very unnatural – 5 looks great)</legend>${likert("quality", QUALITY)}</fieldset>
  <fieldset><legend>Synchronization with the music (1 poor – 5 excellent)</legend>${likert("sync", SYNC)}</fieldset>
  ${attention ? `<fieldset id="attention"><legend></legend>${likert("attention", QUALITY)}</fieldset>` : ""}
  <p><button id="go" disabled>Next</button> <span id="error" class="error"></span></p>`;
  if (attention) main.querySelector("#attention legend").textContent = state.attention.prompt;  // the server's sentence, as text
  // Watched = wall-clock seconds while the dance plays forward (at 2x speed a second of
  // watching is still one second, not two of the dance).
  let watched = 0, last = null, lastWall = null;
  const frame = document.getElementById("viewer");
  const timer = setInterval(() => {
    const v = frame.contentWindow && frame.contentWindow.danceViewer;
    if (!v) return;
    const t = v.time(), wall = performance.now() / 1000;
    if (v.playing() && last !== null && t > last) watched += Math.min(wall - lastWall, 1);
    last = t;
    lastWall = wall;
    document.getElementById("watched").textContent = watched.toFixed(1);
  }, 200);
  const chosen = (name) => { const el = main.querySelector(`input[name=${name}]:checked`); return el ? Number(el.value) : null; };
  main.onchange = () => { document.getElementById("go").disabled = !(chosen("quality") && chosen("sync") && (!attention || chosen("attention"))); };
  document.getElementById("go").onclick = async () => {
    try {
      if (attention && !state.attention.done) { await api("/api/attention", { participant: state.participant, value: chosen("attention") }); state.attention.done = true; }
      await api("/api/answer", { participant: state.participant, item: step.item, quality: chosen("quality"), sync: chosen("sync"), watched });
      clearInterval(timer);
      state.answered.push(step.item);
      next();
    } catch (e) { document.getElementById("error").textContent = e.message; }
  };
}

async function done() {
  await api("/api/finish", { participant: state.participant });
  for (const k of [KEY, flag("demographics"), flag("guidelines")]) localStorage.removeItem(k);  // a shared computer: the next person starts anew
  main.innerHTML = `<h2>Thank you!</h2><p>All dances are rated. You can close this page.</p>`;
  document.body.dataset.finished = "1";
}

function next() {
  progress();
  if (!state.demographics_done && !localStorage.getItem(flag("demographics"))) return demographics();
  if (!localStorage.getItem(flag("guidelines"))) return guidelines();
  const step = sequence().find((s) => !state.answered.includes(s.item));
  return step ? dance(step) : done();
}

(async () => {
  const pid = localStorage.getItem(KEY);
  if (pid) {
    try { state = await api(`/api/state/${pid}`); return next(); } catch (e) { localStorage.removeItem(KEY); }
  }
  welcome();
})();
