#!/usr/bin/env python3
"""carf_serve in a real browser (headless Chromium driven by Selenium).

Starts carf_serve on a free port over a trained workspace, opens the page,
types a phrase, picks the view where the phrase's mask is largest from the
strip, checks that the mask overlay loaded and differs from the photo of that
view, drags the free camera once and checks that the frame changed, and saves
a screenshot (.png, or .jpg through Chromium's encoder). Exit 0 on success, 1 on a failed check, 77 when Selenium or
chromedriver is missing.

    browser_test.py --serve BIN/carf_serve --workspace WS --phrase TEXT --screenshot OUT.png
                    [--text-model DIR] [--timeout 120]
"""
import argparse
import base64
import json
import subprocess
import sys
import time
import urllib.parse
import urllib.request

try:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait
except ImportError:
    print("browser_test: python3-selenium is not installed (scripts/setup.sh installs it)")
    sys.exit(77)

# Width, height and a weighted sum of an image's pixels, read back through a canvas.
PIXELS_JS = """
function pixelSignature(img) {
  const c = document.createElement('canvas');
  c.width = img.naturalWidth; c.height = img.naturalHeight;
  const x = c.getContext('2d');
  x.drawImage(img, 0, 0);
  const d = x.getImageData(0, 0, c.width, c.height).data;
  let s = 0;
  for (let i = 0; i < d.length; i += 4) s += d[i] * 1 + d[i + 1] * 3 + d[i + 2] * 7;
  return [c.width, c.height, s];
}
"""

# Of an <img> of the page (null until it has loaded).
SIGNATURE_JS = PIXELS_JS + """
const img = arguments[0];
return img.complete && img.naturalWidth > 0 ? pixelSignature(img) : null;
"""

# Of an image URL loaded on its own (the photo the mask is drawn on).
URL_SIGNATURE_JS = PIXELS_JS + """
const done = arguments[arguments.length - 1];
const img = new Image();
img.onload = () => done(pixelSignature(img));
img.onerror = () => done(null);
img.src = arguments[0];
"""


def fail(message):
    print("browser_test: FAILED: " + message)
    sys.exit(1)


def start_server(args):
    cmd = [args.serve, "--workspace", args.workspace, "--port", "0", "-q"]
    if args.text_model:
        cmd += ["--text-model", args.text_model]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + args.timeout
    while time.time() < deadline:
        line = proc.stdout.readline()
        if not line:
            fail("carf_serve exited before listening (exit %s)" % proc.poll())
        if line.startswith("carf_serve: http://"):
            return proc, line.split()[1].rstrip("/")
    fail("carf_serve did not start within %d s" % args.timeout)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--serve", required=True)
    p.add_argument("--workspace", required=True)
    p.add_argument("--phrase", required=True)
    p.add_argument("--screenshot", required=True)
    p.add_argument("--text-model", default="")
    p.add_argument("--timeout", type=int, default=120)
    args = p.parse_args()

    proc, url = start_server(args)
    driver = None
    try:
        opts = webdriver.ChromeOptions()
        for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1500,1100"):
            opts.add_argument(a)
        opts.binary_location = "/usr/bin/chromium"
        try:
            driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
        except Exception as e:  # no chromedriver, or it cannot start
            print("browser_test: chromedriver unavailable (%s); scripts/setup.sh installs chromium-driver" % str(e).splitlines()[0])
            sys.exit(77)
        driver.set_script_timeout(args.timeout)
        wait = WebDriverWait(driver, args.timeout)
        driver.get(url + "/")
        wait.until(lambda d: d.find_element(By.TAG_NAME, "body").get_attribute("data-ready") == "1")

        # The phrase's largest mask, from the same endpoint the strip uses.
        answer = json.load(urllib.request.urlopen(url + "/api/query?" + urllib.parse.urlencode({"text": args.phrase})))
        best = max(answer["views"], key=lambda v: v["area"])
        if best["area"] <= 0:
            fail("the phrase %r selects nothing on any view" % args.phrase)

        box = driver.find_element(By.ID, "text")
        box.clear()
        box.send_keys(args.phrase)
        driver.find_element(By.ID, "go").click()
        wait.until(lambda d: d.find_element(By.TAG_NAME, "body").get_attribute("data-answered") == "1")
        if driver.find_element(By.ID, "error").text.strip():
            fail("the page reports: " + driver.find_element(By.ID, "error").text)
        driver.find_elements(By.CSS_SELECTOR, ".thumb")[best["index"]].click()
        view = driver.find_element(By.ID, "view")
        wait.until(lambda d: "view=%d" % best["index"] in view.get_attribute("src") and
                   d.execute_script(SIGNATURE_JS, view) is not None)
        mask_sig = driver.execute_script(SIGNATURE_JS, view)
        photo_sig = driver.execute_async_script(URL_SIGNATURE_JS, "/api/view.png?view=%d&kind=photo" % best["index"])
        if photo_sig is None:
            fail("the photo of view %d did not load" % best["index"])
        if mask_sig[:2] != photo_sig[:2]:
            fail("the mask is %sx%s, the photo %sx%s" % (mask_sig[0], mask_sig[1], photo_sig[0], photo_sig[1]))
        if mask_sig[2] == photo_sig[2]:
            fail("the mask overlay equals the blank photo")
        print("browser_test: mask on %s (%.1f%% of the view) differs from the photo" % (best["name"], 100 * best["area"]))

        orbit = driver.find_element(By.ID, "orbit")
        wait.until(lambda d: d.execute_script(SIGNATURE_JS, orbit) is not None and int(orbit.get_attribute("data-frames") or 0) >= 1)
        wait.until(lambda d: "text=" in orbit.get_attribute("src") and d.execute_script(SIGNATURE_JS, orbit) is not None)
        time.sleep(0.5)  # the last frame the answer asked for
        frames = int(orbit.get_attribute("data-frames") or 0)
        before = driver.execute_script(SIGNATURE_JS, orbit)
        ActionChains(driver).click_and_hold(orbit).move_by_offset(90, 0).move_by_offset(60, 10).release().perform()
        wait.until(lambda d: int(orbit.get_attribute("data-frames") or 0) > frames and
                   d.execute_script("return arguments[0].complete", orbit))
        wait.until(lambda d: d.execute_script(SIGNATURE_JS, orbit) != before)
        print("browser_test: the orbit frame changed after a drag")
        if args.screenshot.endswith((".jpg", ".jpeg")):
            # Chromium's own JPEG encoder, through the DevTools protocol (a page of photos is ~1 MB as PNG).
            shot = driver.execute_cdp_cmd("Page.captureScreenshot", {"format": "jpeg", "quality": 82})
            with open(args.screenshot, "wb") as f:
                f.write(base64.b64decode(shot["data"]))
        else:
            driver.save_screenshot(args.screenshot)
        print("browser_test: screenshot " + args.screenshot)
    finally:
        if driver is not None:
            driver.quit()
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
    if proc.returncode not in (0, -15):
        fail("carf_serve exited with %s on SIGTERM" % proc.returncode)
    print("browser_test: passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
