// The MLflow runs-table screenshot of README and docs/reliability.md (docs/mlflow_runs.png), from a real browser.
// Needs Chromium and puppeteer-core (not project dependencies):  apt install chromium; npm i puppeteer-core@23
// With the UI serving the project's store (make ui, port 5000):  node docs/make_mlflow_screenshot.js OUT.png
const puppeteer = require('puppeteer-core');
const sleep = (ms) => new Promise(r => setTimeout(r, ms));
(async () => {
  const browser = await puppeteer.launch({executablePath: '/usr/bin/chromium', args: ['--no-sandbox', '--disable-gpu'], headless: true});
  const page = await browser.newPage();
  await page.setViewport({width: 1900, height: 500});
  await page.goto('http://127.0.0.1:5000/#/experiments/' + (process.env.EXPERIMENT_ID || '1') + '/runs?orderByKey=metrics.%60test%2Fsequence%2Ff1_weighted%60&orderByAsc=false', {waitUntil: 'networkidle0'});
  await sleep(3000);
  await page.locator('::-p-text(Model training)').click(); await sleep(1000);
  const close = await page.$('button[aria-label="Close"]'); if (close) { await close.click(); await sleep(700); }
  for (const name of ['test/sequence/f1_weighted', 'test/utterance/f1_weighted', 'test/first/f1_weighted', 'trainer.precision']) {
    let search = await page.$('input[placeholder="Search columns"]');
    if (!search) { await page.locator('::-p-text(Columns)').click(); await sleep(800); search = await page.$('input[placeholder="Search columns"]'); }
    await search.click({clickCount: 3}); await search.type(name); await sleep(900);
    const hit = await page.evaluateHandle((name, input) => {
      let box = input;  // climb to the dropdown around the search box: the first ancestor holding checkboxes
      while (box.parentElement && box.querySelectorAll('[role="checkbox"], input[type="checkbox"]').length < 3) box = box.parentElement;
      const nodes = Array.from(box.querySelectorAll('*')).filter(e => e.children.length === 0 && e.textContent.trim() === name);
      return nodes[0] || null;
    }, name, search);
    const el = hit.asElement();
    console.log(name, el ? 'found' : 'missing');
    if (el) { await el.click(); await sleep(700); }
  }
  await page.keyboard.press('Escape'); await sleep(1500);
  await page.mouse.click(900, 470); await sleep(800);
  await page.screenshot({path: process.argv[2] || 'mlflow_runs.png'});
  await browser.close();
})();
