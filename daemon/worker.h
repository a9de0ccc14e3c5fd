// One thread that runs jobs in order, for work that may wait on a disk (a
// config file on a slow or frozen filesystem) and must not wait on the event
// loop. A job hands its result back with EventLoop::post. Jobs not started
// when the worker is destroyed are dropped; the one running is waited for.
#pragma once
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>

namespace gyrod {

class Worker {
public:
    Worker();
    ~Worker();
    Worker(const Worker&) = delete;
    Worker& operator=(const Worker&) = delete;
    void post(std::function<void()> job);

private:
    void run();
    std::mutex mu_;
    std::condition_variable cv_;
    std::deque<std::function<void()>> jobs_;
    bool stop_ = false;
    std::thread thread_;  // last: started once the rest is made
};

}  // namespace gyrod
