// The dashboard: a hash router between the job list (#/) and a job page (#/jobs/<id>), the
// totals per status in the header, and the API key dialog.
import './style.css';
import { apiKey, onUnauthorized, setApiKey } from './api.js';
import { renderJobList } from './list.js';

const app = document.getElementById('app');
let teardown = null;

async function route() {
  teardown?.();
  teardown = null;
  const hash = location.hash.replace(/^#/, '') || '/';
  const [path, query = ''] = hash.split('?');
  const params = new URLSearchParams(query);
  const job = /^\/jobs\/([0-9a-f-]{36})$/i.exec(path);
  window.scrollTo(0, 0);
  if (job) {
    const { renderJobPage } = await import('./job.js');
    teardown = renderJobPage(app, job[1]);
  } else {
    teardown = renderJobList(app, { status: params.get('status') || '', since: params.get('since') || '' });
  }
}

// --- API key --------------------------------------------------------------------------------

const dialog = document.getElementById('key-dialog');
const keyInput = document.getElementById('key-input');
const keyButton = document.getElementById('key-button');

function showKeyState() {
  keyButton.textContent = apiKey() ? 'API key ✓' : 'API key';
}

function askForKey() {
  if (dialog.open) return;
  keyInput.value = apiKey();
  dialog.showModal();
  keyInput.focus();
}

dialog.addEventListener('close', () => {
  if (dialog.returnValue === 'save') setApiKey(keyInput.value.trim());
  else if (dialog.returnValue === 'clear') setApiKey('');
  else return;
  showKeyState();
  route();
});
keyButton.addEventListener('click', askForKey);
onUnauthorized(askForKey);
showKeyState();

window.addEventListener('hashchange', route);
route();
