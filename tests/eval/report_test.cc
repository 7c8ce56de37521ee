// The report's pieces that need no browser: escaping and the training log's curves.
#include <gtest/gtest.h>

#include "carf/eval/report.h"

namespace carf::eval {
namespace {

TEST(Report, EscapesTextAndReadsCurves) {
  EXPECT_EQ(HtmlEscape("the <b> & \"c\""), "the &lt;b&gt; &amp; &quot;c&quot;");
  const std::string log =
      "step,loss,l_2view,l_con,tau,grad_norm,steps_per_s,seconds\n"
      "10,0.9,0.7,0.2,0.1,1,2,3\n"
      "20,0.5,0.4,0.1,0.1,1,2,6\n"
      "30,0.4,0.3\n";  // a torn last row is left out
  const std::vector<ReportCurve> curves = ReadTrainingCurves(log);
  ASSERT_EQ(curves.size(), 3u);
  EXPECT_EQ(curves[0].name, "loss");
  ASSERT_EQ(curves[0].points.size(), 2u);
  EXPECT_DOUBLE_EQ(curves[0].points[1].first, 20);
  EXPECT_DOUBLE_EQ(curves[0].points[1].second, 0.5);
  EXPECT_DOUBLE_EQ(curves[2].points[0].second, 0.2);
  EXPECT_TRUE(ReadTrainingCurves("").empty());
  // The page carries its self-check and the escaped title.
  ReportInput in;
  in.title = "scene <1>";
  const std::string html = RenderReportHtml(in);
  EXPECT_NE(html.find("scene &lt;1&gt;"), std::string::npos);
  EXPECT_NE(html.find("imagesOk"), std::string::npos);
}

}  // namespace
}  // namespace carf::eval
